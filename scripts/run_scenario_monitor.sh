#!/usr/bin/env bash
# The scenario monitor: prints the run's progress and exits with its verdict (docs/nodes.md).
#   scripts/run_scenario_monitor.sh [ROS arguments...]
# Its parameters are the shared ones plus wall_timeout and progress_period (defaults in the node).
# Extra arguments are appended: `-p name:=value`, `--params-file more.yaml` (later files win).
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ "${WMR_ROOT:-}" != "$ROOT" ] || ! command -v ros2 >/dev/null 2>&1; then
  # shellcheck disable=SC1091
  source "$ROOT/scripts/env.sh"
fi
exec ros2 run wmr_analysis scenario_monitor --ros-args \
  --params-file "$ROOT/config/robot.yaml" --params-file "$ROOT/config/scenario.yaml" \
  "$@"
