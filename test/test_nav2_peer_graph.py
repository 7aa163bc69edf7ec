"""The Nav2 peer on the in-process graph against the offline runner, on a short path with one
corner: the controller node and the supervisor's Lyapunov copy both read the latched
/reference_path (``needs_path``), the offline runner the same poses, so the graph steps through
the same /odom and the supervisor reports the same V, step for step."""
import sys
from pathlib import Path

import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

sys.path.insert(0, str(Path(__file__).resolve().parent))
from wmr_common.graph import Graph, config_files
from wmr_bringup.inprocess import OdomLog, assert_graph_equals_offline
from wmr_common.params import default_config_dir
CONFIG = Path(default_config_dir())

from wmr_tools.monitor_node import EXIT_COMPLETE, ScenarioMonitorNode
from wmr_analysis.offline import run_metrics
from wmr_scenario.scenario import load_scenario
from wmr_common.codec import decode_supervisor_state
from wmr_common.node_support import STEP_QOS
from wmr_controllers.controller_node import ControllerNode
from wmr_dynamics_sim.plant_node import PlantNode
from wmr_supervisor.supervisor_node import SupervisorNode
from wmr_nav2_peer.nav2_peer import NS_TICK, NS_VC, NS_WC
from wmr_trajectory.generator_node import TrajectoryGeneratorNode

WAYPOINTS = [0.0, 0.0, 1.0, 0.0, 1.0, 0.6]  # one 90-degree corner, 1.6 m


class StateLog(Node):
    """V of every /supervisor/state: stamp [ns] -> {mode: V}."""

    def __init__(self, **kwargs):
        super().__init__('state_log', **kwargs)
        self.lyapunov = {}
        self.create_subscription(DiagnosticArray, 'supervisor/state', self._on_state, STEP_QOS)

    def _on_state(self, msg):
        state = decode_supervisor_state(msg)
        self.lyapunov[state.stamp_ns] = state.lyapunov


def test_nav2_peer_graph_equals_offline_step_for_step(tmp_path):
    extra = tmp_path / 'short.yaml'
    extra.write_text(yaml.safe_dump({'trajectory_generator': {'ros__parameters': {
        'polyline': {'waypoints': WAYPOINTS}}}}))
    cfg = load_scenario('polyline', 'nav2_peer', str(CONFIG), [str(extra)])
    metrics, run = run_metrics(cfg)
    assert metrics['completed'] and metrics['switch_count'] == 0
    files = config_files('nav2_peer', CONFIG) + [extra]
    with Graph(tmp_path, overrides={'trajectory_generator': {'trajectory': 'polyline'}},
               files=files) as graph:
        odom = graph.add(OdomLog)
        states = graph.add(StateLog)
        monitor = graph.add(ScenarioMonitorNode, exit_on_verdict=False)
        plant = graph.add(PlantNode)
        graph.add(TrajectoryGeneratorNode)
        graph.add(ControllerNode, node_name='nav2_peer_controller')
        graph.add(SupervisorNode)
        graph.spin_until(lambda: monitor.verdict is not None, 300.0, "the monitor's verdict")
    assert monitor.verdict == EXIT_COMPLETE
    assert plant.command_timeouts == 0
    assert assert_graph_equals_offline(odom.samples, [], run.data) == []
    # every state up to the completion step (the graph stops at the verdict, maybe before the
    # last state reaches the log)
    stamps = np.round(run.data.t * 1e9).astype(np.int64)
    seen = [i for i, s in enumerate(stamps) if s in states.lyapunov]
    assert seen == list(range(len(seen))) and len(seen) >= len(stamps) - 1
    graph_v = np.array([states.lyapunov[stamps[i]]['follow'] for i in seen])
    np.testing.assert_array_equal(graph_v, run.data.lyapunov['follow'][:len(seen)])
    assert np.all(np.isfinite(graph_v)) and graph_v[0] > 0.0


def test_the_shim_turns_a_misaligned_start_on_the_spot_then_hands_over(tmp_path, monkeypatch):
    # The robot starts facing 1.0 rad to the left of a path along +x: the sampled point 0.5 m ahead
    # is 1.0 rad off (> 0.785), so the shim rotates in place (v = 0) until the error is below the
    # disengage threshold 0.3925 rad, then RPP drives off.
    extra = tmp_path / 'misaligned.yaml'
    extra.write_text(yaml.safe_dump({
        'trajectory_generator': {'ros__parameters': {'polyline': {'waypoints': [0.0, 0.0, 2.0, 0.0]}}},
        'plant': {'ros__parameters': {'initial': {'yaw': 1.0}}}}))
    cfg = load_scenario('polyline', 'nav2_peer', str(CONFIG), [str(extra)])
    # The offline runner runs a copy of each controller: log through the class.
    cls = type(cfg.controllers['nav2_peer_controller'])
    rotating = []
    torques = cls.torques

    def logged(self, m, ref=None):
        tick = self.state[NS_TICK]
        tau = torques(self, m, ref)
        if self.state[NS_TICK] != tick:  # a new twist computed at this step
            rotating.append((m.stamp, self.rotating, (self.state[NS_VC], self.state[NS_WC])))
        return tau

    monkeypatch.setattr(cls, 'torques', logged)
    metrics, run = run_metrics(cfg)
    assert metrics['completed']
    assert metrics['max_angular_accel_radps2'] <= 3.0 * 1.02
    assert rotating[0][1] and rotating[0][2][0] == 0.0 and rotating[0][2][1] < 0.0  # turns right
    handover = next(stamp for stamp, rot, _ in rotating if not rot)
    assert all(rot for stamp, rot, _ in rotating if stamp < handover)   # one rotation, then RPP
    k = int(round(handover / cfg.period))
    # the sampled point lies on the path ahead, so the error is about the heading itself
    assert abs(run.data.yaw[k]) < 0.3925 + 0.02 and abs(run.data.yaw[k - 50]) > 0.3925 - 0.02
    assert np.max(np.abs(run.data.v[:k])) < 0.01   # on the spot (P_o) while it rotates
    assert np.min(run.data.omega[:k]) < -0.5
