#!/usr/bin/env bash
# The README's first command: set up if needed, then the whole story on the
# simulated arm (collect -> record -> learn -> control). Options: see
# `scripts/demo.sh --help` (--paper for the paper's settings).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
exec python scripts/demo.py "$@"
