"""``position_controller``: Controller 1 of the paper (output P_c, eq. 9) as a node.

    ros2 run wmr_controllers position_controller --ros-args \
        --params-file config/robot.yaml --params-file config/controllers.yaml

See :mod:`wmr_controllers.controller_node` and docs/nodes_control.md.
"""
import sys

from .controller_node import main_for


def main(args=None) -> int:
    return main_for('position', args)


if __name__ == '__main__':
    sys.exit(main())
