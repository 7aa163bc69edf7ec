"""Bad input against real processes (issue 5, "Bad input"): parameter files each node refuses at
start-up, the same refusals through scripts/run_scenario.sh, hostile torque commands to a plant
process, and the enable / hold services of running nodes called twice. docs/faults.md lists every
case and what the system did.

Already covered elsewhere (and not repeated here): run_scenario.sh's own arguments and a plant
refusing friction.coulomb < 0 (test/test_run_scenario.py); the recorder's parameters
(src/wmr_bag/test/test_recorder.py); in one process, the plant's command validation and
timeouts (src/wmr_dynamics_sim/test/test_plant_node.py), enable idempotence
(src/wmr_controllers/test/test_controller_node.py) and hold idempotence
(src/wmr_trajectory/test/test_generator_node.py).
"""
from __future__ import annotations

import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from wmr_common.graph import write_parameter_file
from wmr_common.params import default_config_dir
CONFIG = Path(default_config_dir())
from scenario_process import (ROOT, Peer, ScenarioRun, domain_id, parse_summary, ros_env,
                              start_node, stop_node)

# --- parameter files refused by each node ------------------------------------------------------------
# (id, script, sections of the extra parameter file, node that refuses, parameter, reason pattern).
# Each file is given after the node's configuration files, as run_scenario.sh gives --params-file.
NODE_CASES = [
    ('unknown-key', 'run_plant.sh', {'plant': {'frobnicate': 1.0}},
     'plant', 'frobnicate', 'unknown parameter'),
    ('unknown-shared-key', 'run_trajectory_generator.sh', {'/**': {'robot.mas': 5.0}},
     'trajectory_generator', 'robot.mas', 'unknown parameter'),
    ('wrong-type-over-an-earlier-value', 'run_plant.sh', {'plant': {'lockstep_timeout': 'fast'}},
     'plant', 'lockstep_timeout', r"must be of type double \(got str 'fast'\)"),
    ('wrong-type-shared', 'run_plant.sh', {'/**': {'robot.mass': 'heavy'}},
     'plant', 'robot.mass', r"must be of type double \(got str 'heavy'\)"),
    ('wrong-type-number-for-bool', 'run_plant.sh', {'plant': {'friction.enabled': 1.0}},
     'plant', 'friction.enabled', r'must be of type bool \(got float 1.0\)'),
    ('wrong-type-number-for-array', 'run_heading_controller.sh', {'heading_controller': {'kp': 100.0}},
     'heading_controller', 'kp', r'must be of type double_array \(got float 100.0\)'),
    ('wrong-type-array-for-number', 'run_position_controller.sh', {'/**': {'control_period': [0.001]}},
     'position_controller', 'control_period', r'must be of type double \(got list'),
    ('mass-zero', 'run_plant.sh', {'/**': {'robot.mass': 0.0}}, 'plant', 'robot.mass', r'must be > 0 \(got 0\)'),
    ('mass-negative', 'run_position_controller.sh', {'/**': {'robot.mass': -5.0}},
     'position_controller', 'robot.mass', r'must be > 0 \(got -5\)'),
    ('inertia-zero', 'run_heading_controller.sh', {'/**': {'robot.inertia': 0.0}},
     'heading_controller', 'robot.inertia', r'must be > 0'),
    ('inertia-negative', 'run_plant.sh', {'/**': {'robot.inertia': -0.01}}, 'plant', 'robot.inertia', r'must be > 0'),
    ('d-zero', 'run_position_controller.sh', {'/**': {'robot.d': 0.0}},
     'position_controller', 'robot.d', r'must be > 0 \(got 0\)'),
    ('d-zero-supervisor', 'run_supervisor.sh', {'/**': {'robot.d': 0.0}}, 'supervisor', 'robot.d', r'must be > 0'),
    ('b-zero', 'run_plant.sh', {'/**': {'robot.b': 0.0}}, 'plant', 'robot.b', r'must be > 0'),
    ('b-negative', 'run_heading_controller.sh', {'/**': {'robot.b': -0.1}},
     'heading_controller', 'robot.b', r'must be > 0 \(got -0.1\)'),
    ('r-zero', 'run_plant.sh', {'/**': {'robot.r': 0.0}}, 'plant', 'robot.r', r'must be > 0'),
    ('r-negative', 'run_position_controller.sh', {'/**': {'robot.r': -0.03}},
     'position_controller', 'robot.r', r'must be > 0'),
    ('kp-negative', 'run_position_controller.sh', {'position_controller': {'kp': [-4.0, 4.0]}},
     'position_controller', 'kp', r'must be > 0 \(got -4\)'),
    ('kd-negative', 'run_heading_controller.sh', {'heading_controller': {'kd': [20.0, -10.0]}},
     'heading_controller', 'kd', r'must be > 0 \(got -10\)'),
    ('kd-zero', 'run_position_controller.sh', {'position_controller': {'kd': [0.0, 4.0]}},
     'position_controller', 'kd', r'must be > 0 \(got 0\)'),
    ('disturbance-gain-zero', 'run_position_controller.sh', {'position_controller': {'disturbance_gain': 0.0}},
     'position_controller', 'disturbance_gain', r'must be > 0'),
    ('disturbance-bandwidth-negative', 'run_heading_controller.sh',
     {'heading_controller': {'disturbance_bandwidth': -50.0}}, 'heading_controller',
     'disturbance_bandwidth', r'must be >= 0'),
    ('max-speed-zero', 'run_position_controller.sh', {'/**': {'limits.max_speed': 0.0}},
     'position_controller', 'limits.max_speed', r'must be > 0'),
    ('max-lateral-accel-negative', 'run_heading_controller.sh', {'/**': {'limits.max_lateral_accel': -3.0}},
     'heading_controller', 'limits.max_lateral_accel', r'must be > 0'),
    ('max-angular-accel-zero', 'run_plant.sh', {'/**': {'limits.max_angular_accel': 0.0}},
     'plant', 'limits.max_angular_accel', r'must be > 0'),
    ('period-not-whole-substeps', 'run_plant.sh', {'/**': {'control_period': 0.00125}},
     'plant', 'physics_substep', r'control_period: 0.00125 s is not a whole number of 0.0005 s periods'),
    ('substep-not-dividing-period', 'run_plant.sh', {'plant': {'physics_substep': 0.0003}},
     'plant', 'physics_substep', r'control_period: 0.001 s is not a whole number of 0.0003 s periods'),
    ('period-zero', 'run_trajectory_generator.sh', {'/**': {'control_period': 0.0}},
     'trajectory_generator', 'control_period', r'must be > 0'),
    ('command-timeout-zero', 'run_plant.sh', {'plant': {'command_timeout': 0.0}},
     'plant', 'command_timeout', r'must be > 0'),
    ('lockstep-timeout-negative', 'run_plant.sh', {'plant': {'lockstep_timeout': -1.0}},
     'plant', 'lockstep_timeout', r'must be > 0'),
    ('realtime-factor-negative', 'run_plant.sh', {'plant': {'realtime_factor': -1.0}},
     'plant', 'realtime_factor', r'must be >= 0'),
    ('max-consecutive-misses-negative', 'run_plant.sh',
     {'plant': {'failsafe': {'max_consecutive_misses': -1}}},
     'plant', 'failsafe.max_consecutive_misses', r'must be >= 0'),
    ('failsafe-max-speed-not-a-number', 'run_plant.sh', {'plant': {'failsafe': {'max_speed': 'fast'}}},
     'plant', 'failsafe.max_speed', r'must be of type double'),
    ('failsafe-max-distance-zero', 'run_plant.sh', {'plant': {'failsafe': {'max_distance': 0.0}}},
     'plant', 'failsafe.max_distance', r'must be > 0'),
    ('supervisor-timeout-zero', 'run_position_controller.sh',
     {'position_controller': {'supervisor_timeout': 0.0}},
     'position_controller', 'supervisor_timeout', r'must be > 0'),
    ('unknown-trajectory', 'run_trajectory_generator.sh', {'trajectory_generator': {'trajectory': 'zigzag'}},
     'trajectory_generator', 'trajectory',
     r"must be one of sparse, dense, polyline, circle, figure_eight \(got 'zigzag'\)"),
    ('speed-zero', 'run_trajectory_generator.sh', {'trajectory_generator': {'speed': 0.0}},
     'trajectory_generator', 'speed', r'must be > 0'),
    ('goal-tolerance-zero', 'run_scenario_monitor.sh', {'/**': {'scenario.goal_tolerance': 0.0}},
     'scenario_monitor', 'scenario.goal_tolerance', r'must be > 0'),
    ('monitor-wall-timeout-negative', 'run_scenario_monitor.sh', {'scenario_monitor': {'wall_timeout': -1.0}},
     'scenario_monitor', 'wall_timeout', r'must be > 0'),
    ('service-timeout-zero', 'run_supervisor.sh', {'supervisor': {'service_timeout': 0.0}},
     'supervisor', 'service_timeout', r'must be > 0'),
    ('edge-to-unknown-mode', 'run_supervisor.sh', {'supervisor': {'automaton.edge.corner.to': 'spin'}},
     'supervisor', 'automaton.edge.corner.to', r"'spin' is not one of the modes \(track, turn\)"),
    ('guard-unknown-signal', 'run_supervisor.sh',
     {'supervisor': {'automaton.edge.aligned.guard': ['wobble < 0.1', 'mlf']}},
     'supervisor', 'automaton.edge.aligned.guard', r"unknown signal 'wobble' in 'wobble < 0.1'"),
]

# Automata of their own (the supervisor without a scheme file): modes, edges, initial mode.
_TRACK = {'automaton.modes': ['track'], 'automaton.mode.track.controller': 'position_controller'}
AUTOMATON_CASES = [
    ('no-initial-mode', dict(_TRACK, **{'automaton.edges': []}),
     'automaton.initial_mode', 'no initial mode given'),
    ('empty-initial-mode', dict(_TRACK, **{'automaton.initial_mode': '', 'automaton.edges': []}),
     'automaton.initial_mode', 'no initial mode given'),
    ('initial-mode-not-a-mode', dict(_TRACK, **{'automaton.initial_mode': 'cruise', 'automaton.edges': []}),
     'automaton.initial_mode', r"'cruise' is not one of the modes \(track\)"),
    ('no-modes', {'automaton.initial_mode': 'track', 'automaton.modes': [], 'automaton.edges': []},
     'automaton.modes', 'no mode: the automaton needs at least one'),
    ('mode-listed-twice', {'automaton.initial_mode': 'track', 'automaton.modes': ['track', 'track'],
                           'automaton.mode.track.controller': 'position_controller'},
     'automaton.modes', r"'track' is listed twice"),
    ('mode-without-controller', {'automaton.initial_mode': 'track', 'automaton.modes': ['track', 'turn'],
                                 'automaton.mode.track.controller': 'position_controller'},
     'automaton.mode.turn.controller', 'required parameter is missing'),
    ('controller-not-a-node-name', dict(_TRACK, **{'automaton.initial_mode': 'track',
                                                   'automaton.mode.track.controller': 'no such node'}),
     'automaton.mode.track.controller', r"'no such node' is not a valid node name"),
    ('edge-from-unknown-mode', dict(_TRACK, **{
        'automaton.initial_mode': 'track', 'automaton.edges': ['e'], 'automaton.edge.e.from': 'spin',
        'automaton.edge.e.to': 'track', 'automaton.edge.e.guard': ['speed > 1.0']}),
     'automaton.edge.e.from', r"'spin' is not one of the modes \(track\)"),
    ('edge-without-guard', dict(_TRACK, **{
        'automaton.initial_mode': 'track', 'automaton.edges': ['e'], 'automaton.edge.e.from': 'track',
        'automaton.edge.e.to': 'track'}),
     'automaton.edge.e.guard', 'required parameter is missing'),
    ('malformed-guard', dict(_TRACK, **{
        'automaton.initial_mode': 'track', 'automaton.edges': ['e'], 'automaton.edge.e.from': 'track',
        'automaton.edge.e.to': 'track', 'automaton.edge.e.guard': ['speed >> 1.0']}),
     'automaton.edge.e.guard', '.'),
    ('unknown-signal', dict(_TRACK, **{
        'automaton.initial_mode': 'track', 'automaton.edges': ['e'], 'automaton.edge.e.from': 'track',
        'automaton.edge.e.to': 'track', 'automaton.edge.e.guard': ['wobble > 1.0']}),
     'automaton.edge.e.guard', r"unknown signal 'wobble'"),
    ('unknown-reset', dict(_TRACK, **{
        'automaton.initial_mode': 'track', 'automaton.edges': ['e'], 'automaton.edge.e.from': 'track',
        'automaton.edge.e.to': 'track', 'automaton.edge.e.guard': ['speed > 1.0'],
        'automaton.edge.e.reset': ['teleport']}),
     'automaton.edge.e.reset', r"unknown reset 'teleport'"),
]


def _run_refusal(command: list[str], domain: int, timeout: float = 90.0):
    try:
        done = subprocess.run(command, cwd=ROOT, env=ros_env(domain), capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        return None, f'still running after {timeout:g} s: {exc.stdout!r} {exc.stderr!r}'
    return done.returncode, done.stdout + done.stderr


@pytest.fixture(scope='module')
def refusals(tmp_path_factory):
    """Every node case and automaton case run at once (a few at a time): id -> (status, output)."""
    folder = tmp_path_factory.mktemp('refusals')
    domain = domain_id()
    commands = {}
    for case_id, script, sections, *_ in NODE_CASES:
        path = write_parameter_file(folder / f'{case_id}.yaml', sections)
        commands[case_id] = ['bash', str(ROOT / 'scripts' / script), '--params-file', str(path)]
    for case_id, values, *_ in AUTOMATON_CASES:
        path = write_parameter_file(folder / f'automaton-{case_id}.yaml', {'supervisor': values})
        commands[f'automaton-{case_id}'] = [
            'bash', '-c', 'source scripts/env.sh >/dev/null && exec ros2 run wmr_supervisor supervisor '
            f'--ros-args --params-file {CONFIG}/robot.yaml --params-file {CONFIG}/scenario.yaml '
            f'--params-file {path}']
    with ThreadPoolExecutor(max_workers=8) as pool:
        futures = {case_id: pool.submit(_run_refusal, command, domain)
                   for case_id, command in commands.items()}
        return {case_id: future.result() for case_id, future in futures.items()}


def assert_one_line_refusal(status, output, node, parameter, reason):
    assert status == 2, f'status {status}:\n{output}'
    lines = [line for line in output.splitlines() if line.strip()]
    assert len(lines) == 1, f'expected one line:\n{output}'
    prefix = f"[{node}] error: parameter '{parameter}' of node '{node}': "
    assert lines[0].startswith(prefix), lines[0]
    assert re.search(reason, lines[0][len(prefix):]), lines[0]
    assert 'Traceback' not in output


@pytest.mark.parametrize('case_id, script, sections, node, parameter, reason', NODE_CASES,
                         ids=[c[0] for c in NODE_CASES])
def test_node_refuses_a_bad_parameter_file_with_one_line(refusals, case_id, script, sections, node,
                                                         parameter, reason):
    assert_one_line_refusal(*refusals[case_id], node, parameter, reason)


@pytest.mark.parametrize('case_id, values, parameter, reason', AUTOMATON_CASES,
                         ids=[c[0] for c in AUTOMATON_CASES])
def test_supervisor_refuses_a_bad_automaton_with_one_line(refusals, case_id, values, parameter, reason):
    assert_one_line_refusal(*refusals[f'automaton-{case_id}'], 'supervisor', parameter, reason)


# --- the same through run_scenario.sh ----------------------------------------------------------------
# (id, extra parameter sections, the nodes that must be named, the parameter, exit status)
# The loop nodes' values are checked by the bring-up with the nodes' own schemas before anything
# starts (status 2, one line, no run directory); a listener's by the node itself (status 3).
SCENARIO_CASES = [
    ('plant-wrong-type', {'plant': {'lockstep_timeout': 'fast'}}, ['plant'], 'lockstep_timeout', 2),
    ('shared-d-zero', {'/**': {'robot.d': 0.0}},
     ['plant', 'trajectory_generator', 'position_controller', 'heading_controller', 'scenario_monitor'],
     'robot.d', 2),
    ('controller-negative-gain', {'position_controller': {'kp': [-4.0, 4.0]}},
     ['position_controller'], 'kp', 2),
    ('supervisor-edge-to-unknown-mode', {'supervisor': {'automaton.edge.corner.to': 'spin'}},
     ['supervisor'], 'automaton.edge.corner.to', 2),
    ('recorder-bad-compression', {'recorder': {'compression': 'brotli'}}, ['recorder'], 'compression', 3),
]


@pytest.fixture(scope='module')
def scenario_refusals(tmp_path_factory):
    """Every run_scenario.sh case at once, each on its own domain: id -> finished ScenarioRun."""
    folder = tmp_path_factory.mktemp('scenario-refusals')
    runs = {case_id: ScenarioRun(folder / case_id, domain_id(), params=sections)
            for case_id, sections, *_ in SCENARIO_CASES}
    runs['absent-controller'] = ScenarioRun(
        folder / 'absent-controller', domain_id(),
        params={'supervisor': {'automaton.mode.turn.controller': 'ghost_controller',
                               'service_timeout': 3.0}})
    try:
        for run in runs.values():
            run.wait(timeout=300)
    finally:
        for run in runs.values():
            run.stop()
    return runs


@pytest.mark.parametrize('case_id, sections, nodes, parameter, status', SCENARIO_CASES,
                         ids=[c[0] for c in SCENARIO_CASES])
def test_run_scenario_names_the_node_that_refused_and_leaves_no_bag(scenario_refusals, case_id,
                                                                    sections, nodes, parameter, status):
    run = scenario_refusals[case_id]
    assert run.returncode == status, run.report()
    assert 'Traceback' not in run.stderr + run.stdout
    assert not run.bag.exists(), 'a bag was left behind'
    if status == 2:  # refused before anything started: one line, nothing written
        node = '|'.join(nodes)
        assert re.fullmatch(rf"\[run\] error: parameter '{re.escape(parameter)}' of node "
                            rf"'({node})': .*\n", run.stderr), run.report()
        assert not run.out.exists()
        return
    # The first refusal stops the graph: of several nodes that would refuse, those still starting
    # are stopped (status 0, or 130 when SIGINT lands while Python is exiting) and not named.
    refused = [node for node, st in run.statuses().items() if st == '2']
    assert refused and set(refused) <= set(nodes), run.report()
    for node in refused:
        assert re.search(rf"\[run\] {node} refused its parameters: \[{node}\] error: "
                         rf"parameter '{re.escape(parameter)}' of node '{node}': ", run.stderr), run.report()
    assert 'failed: a node refused its parameters' in run.stdout


def test_run_scenario_refuses_an_automaton_naming_a_controller_without_a_kind(scenario_refusals):
    """An automaton naming a controller node with no section in config/controllers.yaml (here
    ``ghost_controller``) has no ``kind``: refused before anything starts, naming the node and
    the parameter, exit 2, no run directory."""
    run = scenario_refusals['absent-controller']
    assert run.returncode == 2, run.report()
    assert re.fullmatch(r"\[run\] error: parameter 'kind' of node 'ghost_controller': required.*\n",
                        run.stderr), run.report()
    assert 'Traceback' not in run.stderr + run.stdout
    assert not run.out.exists()


# --- torque commands to a plant process --------------------------------------------------------------
def torque_of(step: int) -> tuple[float, float]:
    """Distinct torques per step, so that a step integrated with the wrong command shows."""
    return 0.02 + 0.001 * (step % 7), 0.015 - 0.0005 * (step % 5)


class CommandPeer:
    """Stands in for the controllers and the supervisor of a plant process: on each /odom of step k,
    ``script(k, stamp)`` gives the commands to send, then (if ``states``) a supervisor state."""

    def __init__(self, peer: Peer, script, states: bool = True):
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState

        from wmr_common.node_support import STEP_QOS
        self.script, self.states = script, states
        self.odom: dict = {}
        self.wheels: dict = {}
        node = peer.node
        self.command_pub = node.create_publisher(JointState, '/wheel_torque_cmd', STEP_QOS)
        self.state_pub = node.create_publisher(DiagnosticArray, '/supervisor/state', STEP_QOS)
        node.create_subscription(Odometry, '/odom', self._on_odom, STEP_QOS)
        node.create_subscription(JointState, '/wheel_states', self._on_wheels, STEP_QOS)

    @staticmethod
    def _ns(stamp) -> int:
        return stamp.sec * 1_000_000_000 + stamp.nanosec

    def _on_wheels(self, msg):
        self.wheels[self._ns(msg.header.stamp) // 1_000_000] = tuple(msg.effort)

    def _on_odom(self, msg):
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        step = self._ns(msg.header.stamp) // 1_000_000  # control period 1 ms (config/robot.yaml)
        if step in self.odom:
            return
        self.odom[step] = msg
        for command in self.script(step, msg.header.stamp):
            self.command_pub.publish(command)
        if self.states:
            state = DiagnosticArray()
            state.header.stamp = msg.header.stamp
            state.status = [DiagnosticStatus(name='supervisor', message='track', hardware_id='wmr')]
            self.state_pub.publish(state)


def command(stamp_ns: int, names, effort):
    from sensor_msgs.msg import JointState
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.name = list(names)
    msg.effort = [float(e) for e in effort]
    return msg


JOINTS = ('right_wheel_joint', 'left_wheel_joint')


def hostile(step: int, stamp_ns: int) -> list:
    """One of each invalid command for the step at ``stamp_ns`` (reason: count per step)."""
    nan, inf = float('nan'), float('inf')
    out = [command(stamp_ns, JOINTS, (nan, 0.0)),                       # not_finite
           command(stamp_ns, JOINTS, (0.01, -inf)),                     # not_finite
           command(stamp_ns, ('right_wheel', 'left_wheel'), (5.0, 5.0)),  # joints
           command(stamp_ns, (JOINTS[0], JOINTS[0]), (5.0, 5.0)),          # joints
           command(stamp_ns, JOINTS + ('caster',), (5.0, 5.0, 0.0)),       # joints
           command(stamp_ns, JOINTS, (5.0,))]                           # effort
    if step >= 1:
        out.append(command(stamp_ns - 1_000_000, JOINTS, (5.0, 5.0)))     # stale_stamp
    return out


def expected_odom(torques):
    """The /odom fields the plant must publish at each step for the torques applied per step."""
    from wmr_common.params import load_parameter_files, validate
    from wmr_common.shared import SHARED
    from wmr_dynamics_sim.model import odom_fields
    from wmr_dynamics_sim.plant_config import PLANT_SCHEMA, PlantConfig
    values = load_parameter_files([str(CONFIG / n) for n in ('robot.yaml', 'scenario.yaml', 'plant.yaml')],
                                  'plant')
    cfg = PlantConfig.from_values(validate(PLANT_SCHEMA + SHARED, values, 'plant', ()))
    integrator, state = cfg.integrator(), cfg.initial
    out = [odom_fields(cfg.robot, state)]
    for tau in torques:
        state = integrator.step(state, *tau)
        out.append(odom_fields(cfg.robot, state))
    return out


def fields_of(msg):
    p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    return p.x, p.y, q.x, q.y, q.z, q.w, tw.linear.x, tw.angular.z


@pytest.mark.timeout(240)
def test_lockstep_plant_process_never_integrates_invalid_commands(tmp_path):
    """Every step gets one of each invalid command (NaN, inf, wrong names, three joints, one
    effort, a stale stamp) before its valid one; step SILENT gets only the invalid
    ones: it waits lockstep_timeout and is integrated with zero torque. /odom equals the model
    integrated with the valid torques alone; the summary counts every refusal by reason."""
    steps, silent, timeout = 30, 12, 0.3
    domain = domain_id()
    params = write_parameter_file(tmp_path / 'plant.yaml', {'plant': {'lockstep_timeout': timeout}})

    def script(step, stamp):
        ns = step * 1_000_000
        if step >= steps:
            return []
        valid = [] if step == silent else [command(ns, JOINTS, torque_of(step))]
        return hostile(step, ns) + valid

    with Peer(domain) as peer:
        commands = CommandPeer(peer, script)
        plant = start_node('run_plant.sh', '--params-file', params, domain=domain,
                           log=tmp_path / 'plant.log')
        try:
            peer.spin_until(lambda: len(commands.odom) > steps and len(commands.wheels) > steps,
                            120.0, f'{steps} steps of the plant process')
            peer.spin_for(1.0)  # the plant now waits for step `steps`, which gets no command
        finally:
            status = stop_node(plant)
    log = (tmp_path / 'plant.log').read_text()
    assert status == 0, log
    torques = [(0.0, 0.0) if k == silent else torque_of(k) for k in range(steps)]
    assert [fields_of(commands.odom[k]) for k in range(steps + 1)] == expected_odom(torques)
    assert commands.wheels[silent + 1] == (0.0, 0.0)
    summary = parse_summary(log)
    assert summary is not None, log
    assert summary['reasons'] == {'joints': 3 * steps, 'effort': steps, 'not_finite': 2 * steps,
                                  'stale_stamp': steps - 1}
    assert summary['invalid'] == 7 * steps - 1
    assert summary['command_timeouts'] >= 1 and summary['duplicates'] == 0
    for reason in ('joints', 'effort', 'not_finite', 'stale_stamp'):
        assert re.search(rf'invalid /wheel_torque_cmd \({reason}: .*: not integrated', log), reason
    assert (f'no valid /wheel_torque_cmd for t = {silent * 0.001:.3f} s within {timeout:g} s: '
            'zero torque for this step') in log
    assert 'Traceback' not in log


@pytest.mark.timeout(240)
def test_real_time_plant_process_holds_the_torque_then_zero_on_invalid_commands(tmp_path):
    """Real time at 0.05x (20 ms of wall time per step): valid commands up to step STOP, then only
    NaN commands. The previous torque is held (deadline misses) until command_timeout (5 steps)
    after the last valid command, then zero; the NaNs are counted, never integrated."""
    stop, timeout_steps, steps = 15, 5, 40
    domain = domain_id()
    params = write_parameter_file(tmp_path / 'plant.yaml', {'plant': {
        'realtime_factor': 0.05, 'command_timeout': timeout_steps * 0.001}})

    def script(step, stamp):
        ns = step * 1_000_000
        if step < stop:
            return [command(ns, JOINTS, torque_of(step))]
        return [command(ns, JOINTS, (float('nan'), 0.0))] if step < steps else []

    with Peer(domain) as peer:
        commands = CommandPeer(peer, script, states=False)  # real time does not wait for them
        plant = start_node('run_plant.sh', '--params-file', params, domain=domain,
                           log=tmp_path / 'plant.log')
        try:
            peer.spin_until(lambda: len(commands.wheels) > steps + 1, 120.0, f'{steps} steps')
        finally:
            status = stop_node(plant)
    log = (tmp_path / 'plant.log').read_text()
    assert status == 0, log
    applied = {k - 1: e for k, e in commands.wheels.items() if k >= 1}  # torque over [t_k, t_k+1)
    on_time = [k for k in range(stop) if applied[k] == torque_of(k)]
    assert len(on_time) >= stop - 3, f'the peer missed too many deadlines: {applied}'
    last_valid = max(on_time)
    for k in range(stop, steps):  # only invalid commands from here on
        held = k - last_valid < timeout_steps
        assert applied[k] == (applied[last_valid] if held else (0.0, 0.0)), (k, applied)
    summary = parse_summary(log)
    assert summary['deadline_misses'] >= steps - stop
    assert summary['reasons'].get('not_finite', 0) >= steps - stop - 1
    assert set(summary['reasons']) <= {'not_finite', 'stale_stamp'}
    assert re.search(r'invalid /wheel_torque_cmd \(not_finite: effort \[nan, 0\.0\]\)', log)


# --- services of running nodes -----------------------------------------------------------------------
@pytest.mark.timeout(180)
def test_lifecycle_and_hold_of_running_nodes_are_idempotent_for_any_caller(tmp_path):
    """From a participant that is not the supervisor (DDS carries no caller identity): deactivate an
    inactive controller, activate it twice, deactivate it twice, hold a held reference, release a
    running one -- each answers success; and the lifecycle's standard ``get_state`` (what
    ``ros2 lifecycle get`` calls on a full ROS 2 install) says active between the activation and
    the deactivation."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    from std_srvs.srv import SetBool
    domain = domain_id()
    processes = [start_node('run_position_controller.sh', domain=domain, log=tmp_path / 'controller.log'),
                 start_node('run_trajectory_generator.sh', domain=domain, log=tmp_path / 'generator.log')]
    try:
        with Peer(domain, 'not_the_supervisor') as peer:
            change = peer.node.create_client(ChangeState, '/position_controller/change_state')
            get_state = peer.node.create_client(GetState, '/position_controller/get_state')

            def lifecycle_get() -> str:
                state = peer.call(get_state, GetState.Request()).current_state
                return f'{state.label} [{state.id}]'

            hold = peer.node.create_client(SetBool, '/trajectory_generator/hold')
            ids = {False: Transition.TRANSITION_DEACTIVATE, True: Transition.TRANSITION_ACTIVATE}
            answers = [peer.call(change, ChangeState.Request(transition=Transition(id=ids[v])))
                       for v in (False, True, True)]
            while_active = lifecycle_get()
            answers += [peer.call(change, ChangeState.Request(transition=Transition(id=ids[v])))
                        for v in (False, False)]
            holds = [peer.call(hold, SetBool.Request(data=v)) for v in (False, True, True, False, False)]
            after = lifecycle_get()
    finally:
        statuses = [stop_node(p) for p in processes]
    assert statuses == [0, 0], [p.read_text() for p in (tmp_path / 'controller.log', tmp_path / 'generator.log')]
    assert [a.success for a in answers + holds] == [True] * 10
    assert (while_active, after) == ('active [3]', 'inactive [2]')
    assert ['unchanged' in h.message for h in holds] == [True, False, True, False, True]
    assert ['held' in h.message for h in holds] == [False, True, True, False, False]


# --- files and output folders of the three jobs (issue 25, items 3 and 4) ----------------------------
# A parameter or study file that is binary or not YAML, an output folder that cannot be created
# (a path under a regular file; the tests run as root, for whom permissions do not refuse) or that
# already holds files: one line naming the file or folder and the problem, exit 2, and nothing run
# or written (no cluster started, no folder created, the existing folder left as it was).
BINARY = bytes(range(128, 256)) * 4  # not UTF-8 from its first byte
NOT_YAML = 'plant:\n  ros__parameters: {mass: [1.0,\n'


def _bad_file(tmp_path: Path, kind: str) -> Path:
    """``tmp_path/bad.yaml`` holding bytes that are not UTF-8 (``binary``) or text that is not YAML."""
    bad = tmp_path / 'bad.yaml'
    if kind == 'binary':
        bad.write_bytes(BINARY)
    else:
        bad.write_text(NOT_YAML)
    return bad


def _job(job: str, out: Path, params: Path | None = None) -> list[str]:
    if job == 'experiment':
        return ['bash', str(ROOT / 'scripts' / 'experiment.sh')] + (
            ['--params-file', str(params)] if params else []) + [str(out)]
    if job == 'offline_experiment':
        return ['bash', str(ROOT / 'scripts' / 'offline_experiment.sh'), '--out', str(out)] + (
            ['--params-file', str(params)] if params else [])
    study = params or CONFIG / 'studies' / 'robustness.yaml'
    return ['bash', str(ROOT / 'scripts' / 'monte_carlo.sh'), '--study', str(study), '--out', str(out)]


JOB_FILE_CASES = [  # (id, job, what the file holds, the problem's words)
    (f'{job}-{kind}', job, kind, reason)
    for job in ('experiment', 'offline_experiment', 'monte_carlo')
    for kind, reason in (('binary', r'not a text file \(byte 0 is not UTF-8\)'),
                         ('not-yaml', r'not valid YAML \(.* at line 3, column 1\)$'))]
JOB_OUT_CASES = [(f'{job}-{kind}', job, kind)
                 for job in ('experiment', 'offline_experiment', 'monte_carlo')
                 for kind in ('under-a-file', 'not-empty')]


def _one_refusal(result, prefix: str) -> str:
    lines = [line for line in (result.stdout + result.stderr).splitlines()
             if line.strip() and not line.startswith('[setup]')]  # experiment.sh sets up first
    assert result.returncode == 2, f'status {result.returncode}:\n{result.stdout}{result.stderr}'
    assert len(lines) == 1, f'expected one line:\n{result.stdout}{result.stderr}'
    assert lines[0].startswith(prefix), lines[0]
    assert 'Traceback' not in result.stdout + result.stderr
    assert '[monte_carlo] ' not in result.stderr  # no cluster started (it names its workers)
    return lines[0]


@pytest.mark.parametrize('case_id, job, kind, reason', JOB_FILE_CASES, ids=[c[0] for c in JOB_FILE_CASES])
def test_a_job_refuses_a_binary_or_non_yaml_file_with_one_line(tmp_path, case_id, job, kind, reason):
    bad = _bad_file(tmp_path, kind)
    out = tmp_path / 'out'
    result = subprocess.run(_job(job, out, bad), capture_output=True, text=True, timeout=180,
                            env=ros_env(domain_id()))
    prefix = 'monte_carlo: error: study ' if job == 'monte_carlo' else 'experiment: error: parameter file '
    line = _one_refusal(result, prefix + str(bad) + ': ')
    assert re.search(reason, line), line
    assert not out.exists()


@pytest.mark.parametrize('case_id, job, kind', JOB_OUT_CASES, ids=[c[0] for c in JOB_OUT_CASES])
def test_a_job_refuses_an_output_folder_it_cannot_write_or_that_holds_files(tmp_path, case_id, job,
                                                                            kind):
    if kind == 'under-a-file':
        (tmp_path / 'file').write_text('a file, not a folder\n')
        out, problem = tmp_path / 'file' / 'out', f'cannot create the folder ({tmp_path / "file"} is a file'
    else:
        out = tmp_path / 'out'
        (out / 'dense-scheme1').mkdir(parents=True)
        (out / 'report.md').write_text('an earlier report\n')
        problem = 'the folder is not empty (2 entries: dense-scheme1, report.md)'
    result = subprocess.run(_job(job, out), capture_output=True, text=True, timeout=180,
                            env=ros_env(domain_id()))
    what = {'experiment': 'experiment: error: report folder',
            'offline_experiment': 'experiment: error: report folder',
            'monte_carlo': 'monte_carlo: error: --out'}[job]
    line = _one_refusal(result, f'{what} {out}: ')
    assert problem in line, line
    if kind == 'not-empty':  # left as it was
        assert sorted(p.name for p in out.iterdir()) == ['dense-scheme1', 'report.md']
        assert (out / 'report.md').read_text() == 'an earlier report\n'


@pytest.mark.parametrize('kind, reason', [('binary', r'not a text file \(byte 0 is not UTF-8\)'),
                                          ('not-yaml', r'not valid YAML \(.* at line 3, column 1\)')])
def test_run_scenario_refuses_a_binary_or_non_yaml_params_file_with_one_line(tmp_path, kind,
                                                                             reason):
    """The bring-up reads every --params-file before anything starts: one line naming the file and
    the problem (not an option it does not concern), exit 2, no run directory, no job-control
    noise."""
    bad = _bad_file(tmp_path, kind)
    out = tmp_path / 'out'
    result = subprocess.run(['bash', str(ROOT / 'scripts' / 'run_scenario.sh'), '--trajectory',
                             'dense', '--scheme', '1', '--out', str(out), '--params-file', str(bad)],
                            capture_output=True, text=True, timeout=180, env=ros_env(domain_id()))
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and not result.stdout, result.stdout + result.stderr
    assert lines[0].startswith(f'[run] error: parameter file {bad}: '), lines[0]
    assert re.search(reason, lines[0]), lines[0]
    assert '--scheme' not in lines[0] and 'Traceback' not in result.stderr
    assert not out.exists()
