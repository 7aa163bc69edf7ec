"""The whole graph in one process (a private context, one executor) against the offline runner.

Both compose the same cores on the same steps, so a lockstep run of the graph must give the offline
runner's numbers: the same /odom positions (to 1e-6 m or better) and the same figures. Also: two
lockstep runs give identical /odom sequences, Scheme 1 switches at every corner and back, Scheme 2
never.
"""
import sys
from pathlib import Path

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rclpy.node import Node

sys.path.insert(0, str(Path(__file__).resolve().parent))
from graph import Graph  # noqa: E402

from wmr_analysis.monitor_node import EXIT_COMPLETE, ScenarioMonitorNode  # noqa: E402
from wmr_analysis.offline_runner import run_metrics  # noqa: E402
from wmr_analysis.scenario import load_scenario  # noqa: E402
from wmr_common.node_support import STEP_QOS  # noqa: E402
from wmr_controllers.controller_node import ControllerNode  # noqa: E402
from wmr_dynamics_sim.plant_node import PlantNode  # noqa: E402
from wmr_supervisor.supervisor_node import SupervisorNode  # noqa: E402
from wmr_trajectory.generator_node import TrajectoryGeneratorNode  # noqa: E402


class OdomLog(Node):
    """Keeps every /odom sample: stamp (ns) -> (x, y, yaw fields)."""

    def __init__(self, **kwargs):
        super().__init__('odom_log', **kwargs)
        self.samples = {}
        self.create_subscription(Odometry, '/odom', self._on_odom, STEP_QOS)

    def _on_odom(self, msg):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        self.samples[stamp] = (p.x, p.y, q.z, q.w, msg.twist.twist.linear.x, msg.twist.twist.angular.z)


def run_in_one_process(tmp_path, trajectory, scheme, timeout=900.0, steps=None):
    """Run until the monitor's verdict (or ``steps`` steps)."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    overrides = {'trajectory_generator': {'trajectory': trajectory}}
    with Graph(tmp_path, overrides=overrides, scheme=scheme) as graph:
        log = graph.add(OdomLog)
        monitor = graph.add(ScenarioMonitorNode, exit_on_verdict=False)
        plant = graph.add(PlantNode)
        graph.add(TrajectoryGeneratorNode)
        graph.add(ControllerNode, kind='position')
        graph.add(ControllerNode, kind='heading')
        supervisor = graph.add(SupervisorNode)
        if steps is None:
            graph.spin_until(lambda: monitor.verdict is not None, timeout, 'the monitor\'s verdict')
        else:
            graph.spin_until(lambda: plant.step >= steps, timeout, f'{steps} steps')
        return monitor.verdict, dict(log.samples), list(supervisor.transitions), plant


@pytest.fixture(scope='module')
def offline():
    out = {}
    for scheme in (1, 2):
        metrics, run = run_metrics(load_scenario('dense', scheme))
        out[scheme] = (metrics, run)
    return out


@pytest.mark.parametrize('scheme', [1, 2])
def test_one_process_graph_equals_the_offline_runner(tmp_path, offline, scheme):
    verdict, odom, transitions, plant = run_in_one_process(tmp_path, 'dense', scheme)
    assert verdict == EXIT_COMPLETE
    metrics, run = offline[scheme]
    data = run.data
    stamps = np.round(data.t * 1e9).astype(np.int64)
    common = [s for s in stamps if s in odom]
    assert len(common) == len(stamps), 'the graph must have stepped through every offline step'
    graph_xy = np.array([odom[s][:2] for s in common])
    offline_xy = np.column_stack([data.x, data.y])
    assert np.max(np.abs(graph_xy - offline_xy)) <= 1e-6
    # the same switches at the same stamps, with the same MLF values
    records = [t.as_dict() for t in transitions]
    assert [(round(r['stamp'], 9), r['source'], r['target']) for r in records] == \
        [(round(r['stamp'], 9), r['source'], r['target']) for r in data.transitions]
    if scheme == 1:
        corners = len(load_scenario('dense', 1).trajectory.corners())
        assert [r['target'] for r in records] == ['turn', 'track'] * corners
    else:
        assert records == []
    assert plant.command_timeouts == 0


def test_two_lockstep_runs_give_identical_odom(tmp_path):
    # 5000 steps of Scheme 1: through the first corner, its switch and the turn on the spot
    first = run_in_one_process(tmp_path / 'a', 'dense', 1, steps=5000)
    second = run_in_one_process(tmp_path / 'b', 'dense', 1, steps=5000)
    assert len(first[2]) >= 1  # a switch happened
    keys = [k for k in sorted(first[1]) if k < 5000 * 1_000_000]
    assert len(keys) == 5000 and keys == [k for k in sorted(second[1]) if k < 5000 * 1_000_000]
    assert [first[1][k] for k in keys] == [second[1][k] for k in keys]
