"""The nodes' executables (``ros2 run <package> <name>``), light to import.

A node's module imports rclpy, numpy and the message packages, which takes a second or more on a
loaded machine. Python turns a SIGINT that lands then into a KeyboardInterrupt with a traceback.
So each executable starts here: SIGINT takes its default action (the process ends by the signal,
silently, as SIGTERM already does) until the node installs its own handling in
``node_support.run_node``, which makes SIGINT and SIGTERM a request to stop. This module imports
nothing of the node before that.

A process started by a command that watches it (the bring-up starts each node so, the experiment
and the benchmark start the bring-up so) has ``WMR_PARENT_PID`` set to the starter's pid: it then
asks the kernel for SIGTERM when the starter dies (``PR_SET_PDEATHSIG``), so that a starter
killed outright (SIGKILL, an out-of-memory kill) leaves no node stepping on by itself; the node
stops as on any SIGTERM, its bag closed.

A process started behind a start gate (``WMR_START_GATE`` names a pipe's read end: the bring-up
starts its processes while it looks for another graph on the domain, so that their imports overlap
that wait) waits, its modules imported, before it joins the domain (:func:`wait_at_gate`, just
before ``rclpy.init``): one byte opens the gate, the end of the pipe without one (the run refused,
or its starter gone) ends the process at once with status 0, having joined nothing.
"""
from __future__ import annotations

import ctypes
import importlib
import os
import signal

PARENT_VARIABLE = 'WMR_PARENT_PID'
GATE_VARIABLE = 'WMR_START_GATE'
_PR_SET_PDEATHSIG = 1


def end_with_parent() -> None:
    """SIGTERM to this process when the process named by ``$WMR_PARENT_PID`` ends (Linux), or at
    once if it has ended already."""
    parent = os.environ.get(PARENT_VARIABLE, '')
    if parent.isdigit():
        end_with_starter(int(parent))


def end_with_starter(parent: int) -> None:
    """SIGTERM to this process when the thread that started it ends (Linux's ``PR_SET_PDEATHSIG``:
    for a process started by its parent's main thread, when the parent ends), or at once if
    ``parent`` has ended already."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):  # not Linux: no such request
        return
    if os.getppid() != parent:    # the starter ended before the request
        os.kill(os.getpid(), signal.SIGTERM)


def wait_at_gate() -> None:
    """Wait at the start gate named by ``$WMR_START_GATE``, if any (once: the variable is removed)."""
    gate = os.environ.pop(GATE_VARIABLE, '')
    if not gate.isdigit():
        return
    try:
        opened = os.read(int(gate), 1)
        os.close(int(gate))
    except OSError:
        opened = b''
    if not opened:
        os._exit(0)


def child_environment(env: dict | None = None) -> dict:
    """``env`` (default: this process's environment) with ``WMR_PARENT_PID`` naming this process,
    for a child that must not outlive it (:func:`end_with_parent`)."""
    return {**(os.environ if env is None else env), PARENT_VARIABLE: str(os.getpid())}


def node_main(target: str):
    """The console-script function of the node whose ``main`` is ``target`` (``module:function``)."""
    module_name, _, function = target.partition(':')

    def main():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        end_with_parent()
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
scenario_monitor = node_main('wmr_tools.monitor_node:main')
live_view = node_main('wmr_tools.live_view_node:main')
