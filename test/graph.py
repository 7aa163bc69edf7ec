"""The in-process harness of the tests: :mod:`wmr_common.graph` (several nodes on a private
context), plus the whole graph of a scheme run in one process and its comparison with the offline
runner.

To import this module from a test anywhere in the tree (pytest runs with ``--import-mode=importlib``)::

    sys.path.insert(0, str(Path(__file__).resolve().parents[N] / 'test'))
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable, Mapping

from nav_msgs.msg import Odometry
from rclpy.node import Node

from wmr_common.codec import stamp_ns
from wmr_common.graph import Graph, config_files, write_parameter_file  # noqa: F401
from wmr_common.node_support import STEP_QOS

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'


class OdomLog(Node):
    """Keeps every odom sample: stamp [ns] -> (x, y, qz, qw, v, omega)."""

    def __init__(self, **kwargs):
        super().__init__('odom_log', **kwargs)
        self.samples = {}
        self.create_subscription(Odometry, 'odom', self._on_odom, STEP_QOS)

    def _on_odom(self, msg):
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        self.samples[stamp_ns(msg.header.stamp)] = (p.x, p.y, q.z, q.w, msg.twist.twist.linear.x,
                                                    msg.twist.twist.angular.z)


def run_in_one_process(tmp_path: Path, trajectory: str, scheme: str = '1', *, timeout: float = 900.0,
                       steps: int | None = None, config_dir: Path = CONFIG,
                       extra_files: Iterable[Path] = (), overrides=None):
    """The whole graph of ``scheme`` in one process, one controller node (the generic one) per
    controller of the automaton, run until the monitor's verdict (or ``steps`` steps).

    Returns (verdict, {stamp: odom fields}, the supervisor's transitions, the plant node).
    """
    from wmr_analysis.monitor_node import ScenarioMonitorNode
    from wmr_analysis.scenario import load_scenario
    from wmr_controllers.controller_node import ControllerNode
    from wmr_dynamics_sim.plant_node import PlantNode
    from wmr_supervisor.supervisor_node import SupervisorNode
    from wmr_trajectory.generator_node import TrajectoryGeneratorNode

    tmp_path.mkdir(parents=True, exist_ok=True)
    extra_files = [Path(f) for f in extra_files]
    cfg = load_scenario(trajectory, scheme, str(config_dir), [str(f) for f in extra_files])
    files = config_files(scheme, config_dir) + extra_files
    sections = {'trajectory_generator': {'trajectory': trajectory}, **(overrides or {})}
    with Graph(tmp_path, overrides=sections, files=files) as graph:
        log = graph.add(OdomLog)
        monitor = graph.add(ScenarioMonitorNode, exit_on_verdict=False)
        plant = graph.add(PlantNode)
        graph.add(TrajectoryGeneratorNode)
        for name in cfg.automaton.controllers:
            graph.add(ControllerNode, node_name=name)
        supervisor = graph.add(SupervisorNode)
        if steps is None:
            graph.spin_until(lambda: monitor.verdict is not None, timeout, "the monitor's verdict")
        else:
            graph.spin_until(lambda: plant.step >= steps, timeout, f'{steps} steps')
        return monitor.verdict, dict(log.samples), list(supervisor.transitions), plant


def assert_graph_equals_offline(odom: Mapping[int, tuple], transitions, data) -> list[dict]:
    """The graph stepped through every step of the offline run ``data`` (a RunData) with the same
    P_o (to 1e-6 m) and took the same transitions at the same stamps; returns the graph's
    transition records."""
    import numpy as np
    stamps = np.round(data.t * 1e9).astype(np.int64)
    common = [s for s in stamps if s in odom]
    assert len(common) == len(stamps), 'the graph must have stepped through every offline step'
    graph_xy = np.array([odom[s][:2] for s in common])
    assert np.max(np.abs(graph_xy - np.column_stack([data.x, data.y]))) <= 1e-6
    records = [t.as_dict() for t in transitions]
    assert [(round(r['stamp'], 9), r['source'], r['target']) for r in records] == \
        [(round(r['stamp'], 9), r['source'], r['target']) for r in data.transitions]
    return records
