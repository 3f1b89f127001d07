#!/usr/bin/env bash
# The test command of the README (and of CI, .ci/run): sets up if needed, checks the code with
# ruff (ruff.toml), then runs the whole suite; fails if either fails.
#   scripts/test.sh [pytest args...]          ruff, then every test (on two workers, the serial ones after)
#   scripts/test.sh --fast [pytest args...]   no ruff; only the tests marked neither ros nor slow
#                                             (pytest.ini: -m "not ros and not slow"), in under 2 minutes
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
fast=0
args=()
for arg in "$@"; do
  if [[ "$arg" == "--fast" ]]; then fast=1; else args+=("$arg"); fi
done
scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
# Keep discovery on this host: concurrent runs on the machine never hear us.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
if [[ $fast == 1 ]]; then
  exec python -m pytest -q -p no:cacheprovider -m "not ros and not slow" ${args[@]+"${args[@]}"} \
    ros_ws/src/*/test tests
fi
lint=0
python -m ruff check --no-cache . || lint=$?
status=0
# Two workers, a test module each at a time (pytest-xdist, --dist loadfile: a module's fixtures are set up
# once): most of the suite waits on real-time ROS loops with a core idle. Each ROS graph has its own domain
# (conftest.py), so the workers never hear each other. The tests marked serial judge a real-time loop by
# its timing and run afterwards, alone.
python -m pytest -q -p no:cacheprovider -n 2 --dist loadfile -m "not serial" ${args[@]+"${args[@]}"} \
  ros_ws/src/*/test tests || status=$?
serial=0
python -m pytest -q -p no:cacheprovider -m serial ${args[@]+"${args[@]}"} ros_ws/src/*/test tests || serial=$?
# 5: no test selected (arguments that leave none of the serial ones)
if [[ $status == 0 && $serial != 0 && $serial != 5 ]]; then status=$serial; fi
if [[ $status == 0 && $lint != 0 ]]; then
  echo "[test] ruff check failed (see above; 'ruff check --fix .' fixes what it can)" >&2
  status=$lint
fi
exit $status
