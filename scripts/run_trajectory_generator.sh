#!/usr/bin/env bash
# The trajectory generator (/reference, /reference_path, /reference_events, ~/hold).
#   scripts/run_trajectory_generator.sh [ROS arguments...]
# Files: config/robot.yaml and config/scenario.yaml (the shared `/**` sections), then
# config/trajectory.yaml; the node's own section overrides a shared value (scripts/lib/run_node.sh).
# Extra arguments are appended: `-p name:=value`, `--params-file more.yaml` (later files win).
set -eo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib/run_node.sh"
run_node trajectory_generator -- "$@"
