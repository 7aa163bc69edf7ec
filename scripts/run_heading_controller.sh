#!/usr/bin/env bash
# Controller 2 (output (eta, phi)), node heading_controller, a managed (lifecycle) node.
#   scripts/run_heading_controller.sh [ROS arguments...]
# It is scripts/run_controller.sh heading_controller [ROS arguments...].
exec "$(dirname "$0")/run_controller.sh" heading_controller "$@"
