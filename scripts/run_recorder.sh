#!/usr/bin/env bash
# The MCAP recorder; give the bag directory with -p recorder:output:=DIR.
#   scripts/run_recorder.sh [ROS arguments...]
# Files: config/robot.yaml and config/scenario.yaml (the shared `/**` sections), then the node's
# own file, so the node's own section overrides a shared value (rcl applies sections in the order
# in which they first appear; docs/nodes.md, "Overriding"). A plain `-p name:=value` joins the
# shared `/**` section: to override a value of the node's own file use `-p <node>:name:=value`
# or a further `--params-file`.
# Extra arguments are appended: `-p name:=value`, `--params-file more.yaml` (later files win).
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ "${WMR_ROOT:-}" != "$ROOT" ] || ! command -v ros2 >/dev/null 2>&1; then
  # shellcheck disable=SC1091
  source "$ROOT/scripts/env.sh"
fi
exec ros2 run wmr_analysis recorder --ros-args \
  --params-file "$ROOT/config/robot.yaml" --params-file "$ROOT/config/scenario.yaml" \
  --params-file "$ROOT/config/recorder.yaml" \
  "$@"
