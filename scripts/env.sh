# Source this file (bash): `source scripts/env.sh` after scripts/setup.sh.
# It activates the venv, puts the venv and the workspace on AMENT_PREFIX_PATH, and, where no
# ros2 command is installed, puts the workspace's minimal `ros2` (run, pkg) on PATH.
WMR_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export WMR_ROOT
_wmr_venv="${WMR_VENV:-$WMR_ROOT/.venv}"
if [ -f /opt/ros/jazzy/setup.bash ] && [ -z "${ROS_DISTRO:-}" ]; then
  # shellcheck disable=SC1091
  source /opt/ros/jazzy/setup.bash
fi
# shellcheck disable=SC1091
source "$_wmr_venv/bin/activate"
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$_wmr_venv:"*) ;;
  *) export AMENT_PREFIX_PATH="$_wmr_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
# shellcheck disable=SC1091
source "$WMR_ROOT/install/setup.bash"
if ! command -v ros2 >/dev/null 2>&1; then
  export PATH="$WMR_ROOT/scripts/bin:$PATH"
fi
# Nothing is announced beyond loopback unless the user says otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
unset _wmr_venv
