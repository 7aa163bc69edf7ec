#!/usr/bin/env bash
# The supervisor (hybrid automaton, enables one controller at a time, /supervisor/state).
#   scripts/run_supervisor.sh [--scheme NAME] [ROS arguments...]
# NAME: the scheme, the automaton file config/supervisor_NAME.yaml (default 1; 1: the paper's
# hybrid automaton, 2: Controller 1 only; `python -m wmr_supervisor.schemes names` lists them).
# Files: config/robot.yaml and config/scenario.yaml (the shared `/**` sections), then the scheme's
# file; the node's own section overrides a shared value (scripts/lib/run_node.sh).
# Extra arguments are appended: `-p name:=value`, `--params-file more.yaml` (later files win).
set -eo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib/run_node.sh"
script_help "$@"
scheme=1
case "${1:-}" in
  --scheme) scheme="${2:-}"; shift 2 || shift ;;
  --scheme=*) scheme="${1#--scheme=}"; shift ;;
esac
run_node supervisor "$scheme" -- "$@"
