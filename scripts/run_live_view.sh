#!/usr/bin/env bash
# The live view: serves the graph's topics to Foxglove over the Foxglove WebSocket protocol, with
# the robot's pose as a frame transform (docs/nodes.md, "live_view"). In Foxglove: Open connection
# -> Foxglove WebSocket -> ws://127.0.0.1:8765, then import docs/foxglove/wmr_layout.json.
#   scripts/run_live_view.sh [ROS arguments...]     (scripts/run_scenario.sh --live-view starts it too)
# Files: config/robot.yaml and config/scenario.yaml (the shared `/**` sections), then
# config/live_view.yaml (host, port, topics, max_rate); the node's own section overrides a shared
# value (scripts/lib/run_node.sh).
# Extra arguments are appended: `-p name:=value`, `--params-file more.yaml` (later files win).
set -eo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib/run_node.sh"
run_node live_view -- "$@"
