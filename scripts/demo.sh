#!/usr/bin/env bash
# The README's first command: set up if needed, then the whole story on the
# simulated arm (collect -> record -> learn -> control): the installed `demo`
# of symrl_demos (ros_ws/src/symrl_demos; `ros2 run symrl_demos demo` alike).
# Options: see `scripts/demo.sh --help` (--paper for the paper's settings).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
exec "$root/ros_ws/install/symrl_demos/lib/symrl_demos/demo" "$@"
