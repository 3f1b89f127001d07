#!/usr/bin/env bash
# The test command of the README: sets up if needed, then runs the whole suite.
#   scripts/test.sh [pytest args...]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
# Keep discovery on this host: concurrent runs on the machine never hear us.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
exec python -m pytest -q -p no:cacheprovider "$@" ros_ws/src/*/test tests
