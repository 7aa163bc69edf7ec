#!/usr/bin/env bash
# Controller 1 (output P_c), node position_controller, a managed (lifecycle) node.
#   scripts/run_position_controller.sh [ROS arguments...]
# It is scripts/run_controller.sh position_controller [ROS arguments...].
exec "$(dirname "$0")/run_controller.sh" position_controller "$@"
