# Source me: `source scripts/env.sh` puts the venv, ROS 2 (wheels) and the
# built workspace on this shell's paths. Safe to source more than once.
# shellcheck shell=bash

_symrl_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)"
if [[ ! -x "$_symrl_root/.venv/bin/python" ]]; then
  echo "symrl: no .venv yet; run scripts/setup.sh first" >&2
  return 1 2>/dev/null || exit 1
fi

_symrl_prepend() {  # _symrl_prepend VAR DIR: put DIR first in VAR, once
  local var="$1" dir="$2" cur
  cur="${!var:-}"
  case ":$cur:" in
    *":$dir:"*) ;;
    *) export "$var=$dir${cur:+:$cur}" ;;
  esac
}

export SYMRL_ROOT="$_symrl_root"
export VIRTUAL_ENV="$_symrl_root/.venv"
_symrl_prepend PATH "$VIRTUAL_ENV/bin"
_symrl_prepend AMENT_PREFIX_PATH "$VIRTUAL_ENV"
_symrl_prepend CMAKE_PREFIX_PATH "$VIRTUAL_ENV"
_symrl_prepend LD_LIBRARY_PATH "$VIRTUAL_ENV/lib"
for _symrl_d in "$VIRTUAL_ENV"/lib/python3*/site-packages/ros_*.libs; do
  [[ -d "$_symrl_d" ]] && _symrl_prepend LD_LIBRARY_PATH "$_symrl_d"
done
# LD_LIBRARY_PATH is set: the wheels' bootstrapper need not re-exec Python.
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"

if [[ -f "$_symrl_root/ros_ws/install/local_setup.bash" ]]; then
  # colcon's script reads unset variables; relax nounset while it runs.
  case $- in *u*) _symrl_u=1; set +u ;; *) _symrl_u=0 ;; esac
  # shellcheck disable=SC1091
  source "$_symrl_root/ros_ws/install/local_setup.bash"
  [[ $_symrl_u == 1 ]] && set -u
  unset _symrl_u
else
  echo "symrl: ros_ws is not built yet; run scripts/setup.sh" >&2
fi
unset _symrl_d _symrl_root
unset -f _symrl_prepend
