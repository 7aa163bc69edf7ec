"""The nodes' executables (``ros2 run <package> <name>``), light to import.

A node's module imports rclpy, numpy and the message packages, which takes a second or more on a
loaded machine. Python turns a SIGINT that lands then into a KeyboardInterrupt with a traceback.
So each executable starts here: SIGINT takes its default action (the process ends by the signal,
silently, as SIGTERM already does) until the node installs its own handling in
``node_support.run_node``, which makes SIGINT and SIGTERM a request to stop. This module imports
nothing of the node before that.
"""
from __future__ import annotations

import importlib
import signal


def node_main(target: str):
    """The console-script function of the node whose ``main`` is ``target`` (``module:function``)."""
    module_name, _, function = target.partition(':')

    def main():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        return getattr(importlib.import_module(module_name), function)()

    main.__doc__ = f'{target}, started with SIGINT at its default action until the node is up.'
    return main


plant = node_main('wmr_dynamics_sim.plant_node:main')
trajectory_generator = node_main('wmr_trajectory.generator_node:main')
controller = node_main('wmr_controllers.controller_node:main')
position_controller = node_main('wmr_controllers.controller_node:position_main')
heading_controller = node_main('wmr_controllers.controller_node:heading_main')
supervisor = node_main('wmr_supervisor.supervisor_node:main')
recorder = node_main('wmr_bag.recorder_node:main')
scenario_monitor = node_main('wmr_analysis.monitor_node:main')
live_view = node_main('wmr_analysis.live_view_node:main')
