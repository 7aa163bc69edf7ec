#!/usr/bin/env bash
# The MCAP recorder; give the bag directory with -p recorder:output:=DIR (in a namespace: a
# --params-file with a /**/recorder: section holding output, as run_scenario.sh writes).
#   scripts/run_recorder.sh [ROS arguments...]
# Files: config/robot.yaml and config/scenario.yaml (the shared `/**` sections), then
# config/recorder.yaml; the node's own section overrides a shared value (scripts/lib/run_node.sh).
# Extra arguments are appended: `-p name:=value`, `--params-file more.yaml` (later files win).
set -eo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib/run_node.sh"
run_node recorder -- "$@"
