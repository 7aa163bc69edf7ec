#!/usr/bin/env bash
# Controller 2 (output (eta, phi)), node heading_controller, with its ~/enable service.
#   scripts/run_heading_controller.sh [ROS arguments...]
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
exec ros2 run wmr_controllers heading_controller --ros-args \
  --params-file "$ROOT/config/controllers.yaml" \
  --params-file "$ROOT/config/robot.yaml" --params-file "$ROOT/config/scenario.yaml" \
  "$@"
