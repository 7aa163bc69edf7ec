#!/usr/bin/env bash
# The supervisor (hybrid automaton, enables one controller at a time, /supervisor/state).
#   scripts/run_supervisor.sh [--scheme 1|2] [ROS arguments...]
# The node's own file comes first: rcl applies `-p name:=value` with the shared `/**` sections, in
# the order in which sections first appear, so a `-p` given here overrides the node's own file only
# when that file's section appears before the first `/**` section (docs/nodes.md, "Overriding").
# Extra arguments are appended: `-p name:=value`, `--params-file more.yaml` (later files win).
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
scheme=1
case "${1:-}" in
  --scheme) scheme="${2:-}"; shift 2 || shift ;;
  --scheme=*) scheme="${1#--scheme=}"; shift ;;
esac
if [ "$scheme" != 1 ] && [ "$scheme" != 2 ]; then
  echo "run_supervisor.sh: --scheme must be 1 or 2 (got '$scheme')" >&2
  exit 2
fi
if [ "${WMR_ROOT:-}" != "$ROOT" ] || ! command -v ros2 >/dev/null 2>&1; then
  # shellcheck disable=SC1091
  source "$ROOT/scripts/env.sh"
fi
exec ros2 run wmr_supervisor supervisor --ros-args \
  --params-file "$ROOT/config/supervisor_scheme$scheme.yaml" \
  --params-file "$ROOT/config/robot.yaml" --params-file "$ROOT/config/scenario.yaml" \
  "$@"
