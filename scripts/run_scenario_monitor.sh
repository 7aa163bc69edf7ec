#!/usr/bin/env bash
# The scenario monitor: prints the run's progress and exits with its verdict (docs/nodes.md).
#   scripts/run_scenario_monitor.sh [ROS arguments...]
# Files: config/robot.yaml and config/scenario.yaml; its own parameters are wall_timeout and
# progress_period (defaults in the node).
# Extra arguments are appended: `-p name:=value`, `--params-file more.yaml` (later files win).
set -eo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib/run_node.sh"
run_node scenario_monitor -- "$@"
