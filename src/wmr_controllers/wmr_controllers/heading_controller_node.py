"""``heading_controller``: Controller 2 of the paper (output (eta, phi), eq. 11) as a node.

    ros2 run wmr_controllers heading_controller --ros-args \
        --params-file config/robot.yaml --params-file config/controllers.yaml

See :mod:`wmr_controllers.controller_node` and docs/nodes_control.md.
"""
import sys

from .controller_node import main_for


def main(args=None) -> int:
    return main_for('heading', args)


if __name__ == '__main__':
    sys.exit(main())
