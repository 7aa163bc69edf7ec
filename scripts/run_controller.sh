#!/usr/bin/env bash
# A trajectory-tracking controller node NAME, a managed (lifecycle) node: the generic controller
# executable under the node name NAME, whose section `/**/NAME:` in config/controllers.yaml gives its
# `kind` and that kind's parameters.
#   scripts/run_controller.sh NAME [ROS arguments...]
# (scripts/run_position_controller.sh and scripts/run_heading_controller.sh are this script with
# NAME position_controller and heading_controller.)
# Files: config/robot.yaml and config/scenario.yaml (the shared `/**` sections), then
# config/controllers.yaml; the node's own section overrides a shared value (scripts/lib/run_node.sh).
# Extra arguments are appended: `-p name:=value`, `--params-file more.yaml` (later files win).
set -eo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib/run_node.sh"
script_help "$@"
name="${1:-}"
if [[ ! "$name" =~ ^[A-Za-z_][A-Za-z0-9_]*$ ]]; then
  echo "run_controller.sh: error: the first argument must be the controller's node name (got '$name')" >&2
  exit 2
fi
shift
run_node "$name" -- -r "__node:=$name" "$@"
