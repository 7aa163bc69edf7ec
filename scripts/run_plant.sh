#!/usr/bin/env bash
# The plant simulator (sim clock, /odom, /wheel_states).
#   scripts/run_plant.sh [ROS arguments...]
# Files: config/robot.yaml and config/scenario.yaml (the shared `/**` sections), then
# config/plant.yaml; the node's own section overrides a shared value (scripts/lib/run_node.sh).
# Extra arguments are appended: `-p name:=value`, `--params-file more.yaml` (later files win).
set -eo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib/run_node.sh"
run_node plant -- "$@"
