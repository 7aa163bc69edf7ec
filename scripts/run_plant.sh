#!/usr/bin/env bash
# The plant simulator (sim clock, /odom, /wheel_states).
#   scripts/run_plant.sh [ROS arguments...]
# The node's own file comes first: rcl applies `-p name:=value` with the shared `/**` sections, in
# the order in which sections first appear, so a `-p` given here overrides the node's own file only
# when that file's section appears before the first `/**` section (docs/nodes.md, "Overriding").
# Extra arguments are appended: `-p name:=value`, `--params-file more.yaml` (later files win).
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ "${WMR_ROOT:-}" != "$ROOT" ] || ! command -v ros2 >/dev/null 2>&1; then
  # shellcheck disable=SC1091
  source "$ROOT/scripts/env.sh"
fi
exec ros2 run wmr_dynamics_sim plant --ros-args \
  --params-file "$ROOT/config/plant.yaml" \
  --params-file "$ROOT/config/robot.yaml" --params-file "$ROOT/config/scenario.yaml" \
  "$@"
