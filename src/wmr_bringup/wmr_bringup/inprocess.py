"""The graph of a scheme in the caller's own process, for integration tests: the composed loop of
:mod:`wmr_bringup.composition` and the scenario monitor on a private context and one executor,
spun by the caller until the monitor's verdict (or a number of steps).

    from wmr_bringup.inprocess import run_in_one_process
    run = run_in_one_process(tmp_path, 'dense', '1')
    run.verdict, run.odom[stamp_ns], run.transitions, run.plant.command_timeouts

Each node gets the parameter files and arguments the bring-up gives it (wmr_bringup.spec), so the
graph is configured as ``ros2 run wmr_bringup run`` configures it; no recorder, no live view.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterable, Mapping, NamedTuple

from nav_msgs.msg import Odometry
from rclpy.node import Node

from wmr_common.codec import stamp_ns
from wmr_common.graph import Graph, write_parameter_file
from wmr_common.node_support import STEP_QOS, enable_bus
from wmr_common.params import default_config_dir

from .composition import build_node, compose
from .spec import RunConfig, graph_of


class OdomLog(Node):
    """Keeps every /odom sample: stamp [ns] -> (x, y, qz, qw, v, omega)."""

    def __init__(self, **kwargs):
        super().__init__('odom_log', **kwargs)
        self.samples: dict[int, tuple] = {}
        self.create_subscription(Odometry, 'odom', self._on_odom, STEP_QOS)

    def _on_odom(self, msg):
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        self.samples[stamp_ns(msg.header.stamp)] = (p.x, p.y, q.z, q.w, msg.twist.twist.linear.x,
                                                    msg.twist.twist.angular.z)


class InProcessRun(NamedTuple):
    verdict: int | None           # the monitor's EXIT_* code (None: stopped at ``steps``)
    odom: dict[int, tuple]        # stamp [ns] -> OdomLog's fields
    transitions: list             # the supervisor's TransitionRecords
    plant: Any                    # the PlantNode (its counters)


def run_in_one_process(out: Path, trajectory: str, scheme: str = '1', *, timeout: float = 900.0,
                       steps: int | None = None, config_dir: str | Path | None = None,
                       extra_files: Iterable[Path] = (),
                       overrides: Mapping[str, Mapping[str, Any]] | None = None,
                       namespace: str = '') -> InProcessRun:
    """The loop of ``scheme`` on ``trajectory`` and the monitor, in this process, until the
    monitor's verdict (or ``steps`` steps); ``overrides``: {node: {parameter: value}}, given last
    to every node. AssertionError after ``timeout`` s of wall time."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sections = {f'/**/{node}': dict(values) for node, values in (overrides or {}).items()}
    sections.setdefault('/**/trajectory_generator', {})['trajectory'] = trajectory
    run_file = write_parameter_file(out / 'run.yaml', sections)
    config = RunConfig(trajectory, scheme, str(config_dir or default_config_dir()),
                       tuple(os.path.abspath(f) for f in extra_files), str(run_file), namespace,
                       record=False)
    graph = graph_of(config)
    with Graph(files=[]) as g:
        log = g.add(OdomLog, namespace='/' + namespace)
        monitor: Any = build_node(graph.node('scenario_monitor'), g.context, namespace,  # a ScenarioMonitor
                                  exit_on_verdict=False).node
        g.nodes.append(monitor)
        g.executor.add_node(monitor)
        members: list = []
        enable_bus(g.context).attach(g.executor)
        compose(graph, g.context, members, spin=g.spin_for)
        for member in members:
            g.nodes.append(member.node)
            g.executor.add_node(member.node)
        plant = members[0].node
        supervisor = members[-1].node
        if steps is None:
            g.spin_until(lambda: monitor.verdict is not None, timeout, "the monitor's verdict")
        else:
            g.spin_until(lambda: plant.step >= steps, timeout, f'{steps} steps')
        return InProcessRun(monitor.verdict, dict(log.samples), list(supervisor.transitions),
                            plant)


def assert_graph_equals_offline(odom: Mapping[int, tuple], transitions, data) -> list[dict]:
    """The graph stepped through every step of the offline run ``data`` (a RunData) with the same
    P_o (to 1e-6 m) and took the same transitions at the same stamps; the graph's transition
    records."""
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
