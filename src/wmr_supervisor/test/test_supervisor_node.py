"""The supervisor node on a real rclpy graph: the two controller nodes, the supervisor and a test node
that fakes the plant and the trajectory generator (publishes /odom and /reference for hand-made
stamps with their /wheel_states, offers /trajectory_generator/hold) -- all in one private context,
one executor.

Every service call and every state publication is recorded in one list, in the order in which
they happen, so that the switching protocol (docs/architecture.md, lockstep step 4) can be checked.
Expected values are derived here: the heading error by hand, V and the torques from controller cores
built from the parameter files through the offline route.
"""
from __future__ import annotations

import math
import os
import pathlib
import subprocess
import sys
import time

import pytest
import rclpy.task
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import Transition
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool
from trajectory_msgs.msg import MultiDOFJointTrajectory

from wmr_common.codec import decode_handover, decode_supervisor_state
from wmr_common.node_support import LATCHED_QOS, STEP_QOS
from wmr_common.params import load_parameter_files
from wmr_controllers.controller_node import ControllerNode
from wmr_controllers.registry import controller_values, make_controller
from wmr_supervisor.signals import BASE_SIGNALS
from wmr_supervisor.supervisor_node import SupervisorNode

ROOT = pathlib.Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / 'test'))
from wmr_common.graph import Graph
from messages import inputs, ns_of, odom_msg, reference_msg, wheels_msg

CONFIG = ROOT / 'config'
FILES = ('robot.yaml', 'scenario.yaml', 'controllers.yaml', 'supervisor_1.yaml')


def config_values(node_name):
    """What the parameter files give ``node_name`` (unvalidated), read without rclpy."""
    return load_parameter_files([str(CONFIG / name) for name in FILES], node_name)


SUPERVISOR = config_values('supervisor')
PERIOD_NS = round(SUPERVISOR['control_period'] * 1e9)
D = SUPERVISOR['robot.d']  # P_c is D ahead of P_o


# --- messages and expectations -------------------------------------------------------------------
def core(node_name):
    return make_controller(controller_values(config_values(node_name), node_name))


def values_of(state: DiagnosticArray) -> dict:
    return {kv.key: kv.value for kv in state.status[0].values}


# --- the graph ------------------------------------------------------------------------------------
class RecordingController(ControllerNode):
    """A controller node that records each activate (``('enable', name, True)``) and deactivate
    (``False``) request its ``change_state`` serves."""

    def __init__(self, kind, events, **kwargs):
        self.events = events
        super().__init__(kind=kind, **kwargs)
        service = self._service_change_state
        serve = service.callback

        def recording(request, response):
            transition = request.transition.id
            if transition in (Transition.TRANSITION_ACTIVATE, Transition.TRANSITION_DEACTIVATE):
                self.events.append(('enable', self.get_name(),
                                    transition == Transition.TRANSITION_ACTIVATE))
            return serve(request, response)
        service.callback = recording


class FakePlantGenerator(Node):
    """Publishes /odom, /wheel_states and /reference; serves /trajectory_generator/hold; records
    the commands and the states."""

    def __init__(self, events, hold_succeeds=True, **kwargs):
        super().__init__('fake_plant_generator', **kwargs)
        self.events = events
        self.hold_succeeds = hold_succeeds
        self.odom = self.create_publisher(Odometry, 'odom', STEP_QOS)
        self.wheels = self.create_publisher(JointState, 'wheel_states', STEP_QOS)
        self.reference = self.create_publisher(MultiDOFJointTrajectory, 'reference', STEP_QOS)
        self.commands, self.states = [], []
        self.create_subscription(JointState, 'wheel_torque_cmd', self.commands.append, STEP_QOS)
        self.create_subscription(DiagnosticArray, 'supervisor/state', self.states.append, STEP_QOS)
        self.handovers = []  # (stamp [ns], controller) of each /supervisor/handover
        self.create_subscription(DiagnosticArray, 'supervisor/handover',
                                 lambda msg: self.handovers.append(decode_handover(msg)),
                                 LATCHED_QOS)
        self.create_service(SetBool, 'trajectory_generator/hold', self._on_hold)

    def _on_hold(self, request, response):
        self.events.append(('hold', request.data))
        response.success = self.hold_succeeds
        response.message = 'held' if request.data else 'released'
        if not self.hold_succeeds:
            response.message = 'refused by the test'
        return response

    def step(self, ns, odom, ref, wheels=None):
        self.odom.publish(odom)
        self.wheels.publish(wheels or wheels_msg(ns))
        self.reference.publish(ref)

    def state_at(self, ns):
        found = [s for s in self.states if ns_of(s.header.stamp) == ns]
        return found[-1] if found else None

    def commands_at(self, ns):
        return [c for c in self.commands if ns_of(c.header.stamp) == ns]


def record_publications(supervisor, events):
    """Record each /supervisor/state and /supervisor/handover at the moment the supervisor publishes
    it (the publishers exist once the start-up is over)."""
    publisher = supervisor._state_publisher
    publish = publisher.publish

    def recording(data):  # the state as sent (CDR bytes)
        state = decode_supervisor_state(data)
        events.append(('state', state.stamp_ns, state.next_mode))
        publish(data)

    publisher.publish = recording
    handover = supervisor._handover_publisher
    publish_handover = handover.publish

    def recording_handover(msg):
        events.append(('handover',) + decode_handover(msg))
        publish_handover(msg)

    handover.publish = recording_handover


def make_graph(events, controllers=('position', 'heading'), hold_succeeds=True, timeout=2.0,
               files=FILES):
    graph = Graph(files=[CONFIG / name for name in files])
    nodes = {kind: graph.add(RecordingController, kind=kind, events=events) for kind in controllers}
    fake = graph.add(FakePlantGenerator, events=events, hold_succeeds=hold_succeeds)
    supervisor = graph.add(SupervisorNode,
                           parameter_overrides=[Parameter('service_timeout', value=timeout)])
    return graph, nodes, fake, supervisor


@pytest.fixture
def events():
    return []


@pytest.fixture
def scheme1(events):
    graph, nodes, fake, supervisor = make_graph(events)
    yield graph, nodes, fake, supervisor
    graph.close()


def run_step(graph, fake, ns, odom, ref, wheels=None):
    fake.step(ns, odom, ref, wheels)
    assert graph.spin_until(lambda: fake.state_at(ns) is not None), f'no state for stamp {ns}'
    return fake.state_at(ns)


STEP_KEYS = ({'mode', 'controller', 'next_mode', 'next_controller', 'reference_held', 'V.track',
              'V.turn'}
             | {f'signal.{name}' for name in BASE_SIGNALS + ('V', 'time_in_mode', 'mlf')})
TRANSITION_KEYS = {'transition.edge', 'transition.source', 'transition.target', 'transition.guard',
                   'mlf.v_end', 'mlf.v_prev_end', 'mlf.held'}


def test_corner_switches_to_turn_and_alignment_back_to_track(scheme1, events):
    graph, nodes, fake, supervisor = scheme1
    assert graph.spin_until(lambda: supervisor.started)
    record_publications(supervisor, events)
    # start-up: every controller but the initial mode's disabled, then the initial one enabled
    assert events == [('enable', 'heading_controller', False),
                      ('enable', 'position_controller', True)]
    assert nodes['position'].enabled and not nodes['heading'].enabled
    position, heading = core('position_controller'), core('heading_controller')

    # step 0: on the reference, heading 0, at rest: stay in track
    t0, t1, t2, t3 = (k * PERIOD_NS for k in range(4))
    odom0, ref0 = odom_msg(t0, 0.0, 0.0, 0.0), reference_msg(t0, D, 0.0, 0.0, 0.0)
    state = run_step(graph, fake, t0, odom0, ref0)
    status = state.status[0]
    assert (status.level, status.name, status.hardware_id, status.message) == \
        (DiagnosticStatus.OK, 'supervisor', 'wmr', 'track')
    kv = values_of(state)
    assert set(kv) == STEP_KEYS
    assert (kv['mode'], kv['controller'], kv['next_mode'], kv['reference_held']) == \
        ('track', 'position_controller', 'track', 'false')
    assert kv['next_controller'] == 'position_controller'  # hands it step 1
    assert kv['V.track'] == repr(position.lyapunov(*inputs(odom0, ref0)))
    assert kv['V.turn'] == repr(heading.lyapunov(*inputs(odom0, ref0)))

    # step 1: the reference heading jumps by 90 degrees (a corner): track -> turn, hold
    mark = len(events)
    odom1, ref1 = odom_msg(t1, 0.0, 0.0, 0.0), reference_msg(t1, D, 0.0, math.pi / 2, 0.005)
    state = run_step(graph, fake, t1, odom1, ref1)
    kv = values_of(state)
    assert set(kv) == STEP_KEYS | TRANSITION_KEYS
    assert (kv['mode'], kv['next_mode'], kv['reference_held']) == ('track', 'turn', 'true')
    assert kv['next_controller'] == 'heading_controller'
    assert math.isclose(float(kv['signal.abs_heading_error']), math.pi / 2, rel_tol=1e-12)
    assert (kv['transition.edge'], kv['transition.source'], kv['transition.target']) == \
        ('corner', 'track', 'turn')
    assert kv['transition.guard'] == '; '.join(SUPERVISOR['automaton.edge.corner.guard'])
    v_track = position.lyapunov(*inputs(odom1, ref1))
    assert kv['mlf.v_end'] == kv['V.track'] == repr(v_track)
    assert (kv['mlf.v_prev_end'], kv['mlf.held']) == ('none', 'true')
    # the outgoing controller disabled, the incoming enabled, the reference held -- in this
    # order -- and only then the state published
    assert events[mark:] == [('enable', 'position_controller', False),
                             ('enable', 'heading_controller', True), ('hold', True),
                             ('handover', t1, 'heading_controller'), ('state', t1, 'turn')]

    # step 2: aligned with the new heading and at rest: turn -> track, release
    mark = len(events)
    odom2 = odom_msg(t2, 0.0, 0.0, math.pi / 2)
    ref2 = reference_msg(t2, D, 0.0, math.pi / 2, 0.005)  # held: the progress has not moved
    state = run_step(graph, fake, t2, odom2, ref2)
    kv = values_of(state)
    assert (kv['mode'], kv['controller'], kv['next_mode'], kv['reference_held']) == \
        ('turn', 'heading_controller', 'track', 'false')
    assert kv['next_controller'] == 'position_controller'
    assert kv['signal.reference_held'] == '1.0'
    assert (kv['transition.edge'], kv['transition.source'], kv['transition.target']) == \
        ('aligned', 'turn', 'track')
    assert kv['mlf.v_end'] == repr(heading.lyapunov(*inputs(odom2, ref2)))
    assert events[mark:] == [('enable', 'heading_controller', False),
                             ('enable', 'position_controller', True), ('hold', False),
                             ('handover', t2, 'position_controller'), ('state', t2, 'track')]

    # step 3: back in track, no transition
    odom3, ref3 = odom_msg(t3, 0.0, 0.0, math.pi / 2), reference_msg(t3, 0.0, D, math.pi / 2, 0.01)
    kv = values_of(run_step(graph, fake, t3, odom3, ref3))
    assert (kv['mode'], kv['next_mode']) == ('track', 'track') and 'transition.edge' not in kv

    # one command per step, from the controller of that step's mode
    assert graph.spin_until(lambda: len(fake.commands_at(t3)) == 1)
    graph.spin_for(0.2)
    expected = [(t0, position, odom0, ref0), (t1, position, odom1, ref1),
                (t2, heading, odom2, ref2), (t3, position, odom3, ref3)]
    for ns, controller, odom, ref in expected:
        for each in (position, heading):  # every controller follows /wheel_states (all at rest)
            each.observe(ns * 1e-9, 0.0, 0.0, (0.0, 0.0))
        commands = fake.commands_at(ns)
        assert len(commands) == 1, f'stamp {ns}: {len(commands)} commands'
        assert tuple(commands[0].effort) == controller.torques(*inputs(odom, ref))
    assert [(r.edge, r.source, r.target) for r in supervisor.transitions] == \
        [('corner', 'track', 'turn'), ('aligned', 'turn', 'track')]
    # a hand-over at start-up (stamp 0) and at each change of controller, none per step
    assert fake.handovers == [(0, 'position_controller'), (t1, 'heading_controller'),
                              (t2, 'position_controller')]
    assert not supervisor.supervisor.faulted and supervisor.exit_status() == 0


def test_switch_between_modes_of_one_controller_calls_no_transition(events):
    """config/supervisor_three_mode.yaml: settle and track both use position_controller, so
    settle -> track awaits the step's command and publishes, with no transition called."""
    graph, nodes, fake, supervisor = make_graph(
        events, files=FILES[:3] + ('supervisor_three_mode.yaml',))
    try:
        assert graph.spin_until(lambda: supervisor.started)
        record_publications(supervisor, events)
        t0, t1, t2 = (k * PERIOD_NS for k in range(3))
        t3 = t2 + PERIOD_NS + 600_000_000  # 0.6 s into settle (its guard: time_in_mode >= 0.5)
        run_step(graph, fake, t0, odom_msg(t0, 0.0, 0.0, 0.0), reference_msg(t0, D, 0.0, 0.0, 0.0))
        kv = values_of(run_step(graph, fake, t1, odom_msg(t1, 0.0, 0.0, 0.0),
                                reference_msg(t1, D, 0.0, math.pi / 2, 0.005)))
        assert (kv['mode'], kv['next_mode']) == ('track', 'turn')
        kv = values_of(run_step(graph, fake, t2, odom_msg(t2, 0.0, 0.0, math.pi / 2),
                                reference_msg(t2, D, 0.0, math.pi / 2, 0.005)))
        assert (kv['mode'], kv['next_mode'], kv['transition.edge']) == ('turn', 'settle', 'aligned')
        mark = len(events)
        # the 600 steps in settle are skipped: the supervisor's own hand-over of t2 (turn -> settle,
        # to the position controller) hands t3 over
        kv = values_of(run_step(graph, fake, t3, odom_msg(t3, 0.0, 0.0, math.pi / 2),
                                reference_msg(t3, D, 0.0, math.pi / 2, 0.6)))
        assert (kv['mode'], kv['controller'], kv['next_mode'], kv['transition.edge']) == \
            ('settle', 'position_controller', 'track', 'settled')
        assert float(kv['signal.time_in_mode']) >= 0.5
        assert events[mark:] == [('state', t3, 'track')]
        assert nodes['position'].enabled and not nodes['heading'].enabled
        assert graph.spin_until(lambda: len(fake.commands_at(t3)) == 1)
    finally:
        graph.close()


def test_a_switch_takes_a_later_command_of_the_outgoing_controller(scheme1, events):
    """In real time a controller that falls behind answers only the newest step it has, so the
    command of the switch step itself may never come: one of a later step will do. Here the
    position controller cannot answer step 1 (its /wheel_states never comes, and it compensates
    the disturbance), and a command stamped step 2 arrives instead, as from a controller that
    skipped step 1. The switch goes through, well inside the 2 s service timeout."""
    graph, nodes, fake, supervisor = scheme1
    assert graph.spin_until(lambda: supervisor.started)
    t0, t1, t2 = (k * PERIOD_NS for k in range(3))
    run_step(graph, fake, t0, odom_msg(t0, 0.0, 0.0, 0.0), reference_msg(t0, D, 0.0, 0.0, 0.0))
    record_publications(supervisor, events)
    mark = len(events)
    fake.odom.publish(odom_msg(t1, 0.0, 0.0, 0.0))
    fake.reference.publish(reference_msg(t1, D, 0.0, math.pi / 2, 0.005))  # a corner
    graph.spin_for(0.3)
    assert fake.state_at(t1) is None and fake.commands_at(t1) == []  # waiting for a command
    later = JointState(name=['right_wheel_joint', 'left_wheel_joint'], effort=[0.0, 0.0])
    later.header.stamp = odom_msg(t2, 0.0, 0.0, 0.0).header.stamp
    fake.create_publisher(JointState, 'wheel_torque_cmd', STEP_QOS).publish(later)
    assert graph.spin_until(lambda: fake.state_at(t1) is not None, 1.5, 'the state of step 1')
    state = fake.state_at(t1)
    assert state.status[0].level == DiagnosticStatus.OK, state.status[0].message
    assert values_of(state)['next_mode'] == 'turn'
    assert events[mark:] == [('enable', 'position_controller', False),
                             ('enable', 'heading_controller', True), ('hold', True),
                             ('handover', t1, 'heading_controller'), ('state', t1, 'turn')]
    assert not supervisor.supervisor.faulted


def test_failed_reset_is_a_published_fault_and_the_steps_go_on(events):
    graph, nodes, fake, supervisor = make_graph(events, hold_succeeds=False)
    try:
        assert graph.spin_until(lambda: supervisor.started)
        t0, t1, t2 = (k * PERIOD_NS for k in range(3))
        run_step(graph, fake, t0, odom_msg(t0, 0.0, 0.0, 0.0), reference_msg(t0, D, 0.0, 0.0, 0.0))
        state = run_step(graph, fake, t1, odom_msg(t1, 0.0, 0.0, 0.0),
                         reference_msg(t1, D, 0.0, math.pi / 2, 0.005))
        status = state.status[0]
        assert status.level == DiagnosticStatus.ERROR
        assert status.message.startswith('fault: hold_reference') and 'refused' in status.message
        kv = values_of(state)
        assert (kv['next_mode'], kv['reference_held']) == ('turn', 'false')
        # in fault: a state every step, never a switch (the aligned guard holds here)
        state = run_step(graph, fake, t2, odom_msg(t2, 0.0, 0.0, math.pi / 2),
                         reference_msg(t2, D, 0.0, math.pi / 2, 0.01))
        kv = values_of(state)
        assert state.status[0].level == DiagnosticStatus.ERROR
        assert (kv['mode'], kv['next_mode']) == ('turn', 'turn') and 'transition.edge' not in kv
        assert supervisor.exit_status() == 1
    finally:
        graph.close()


def test_missing_controller_is_a_fault_state(events):
    graph, nodes, fake, supervisor = make_graph(events, controllers=('position',), timeout=0.5)
    try:
        t0 = 0
        state = run_step(graph, fake, t0, odom_msg(t0, 0.0, 0.0, 0.0),
                         reference_msg(t0, D, 0.0, 0.0, 0.0))
        status = state.status[0]
        assert status.level == DiagnosticStatus.ERROR
        assert status.message.startswith('fault: start-up')
        assert 'heading_controller' in status.message
        assert values_of(state)['V.turn'] == 'nan'
        assert not supervisor.started and supervisor.exit_status() == 1
        assert not nodes['position'].enabled
        assert [e for e in events if e[0] == 'enable'] == []
    finally:
        graph.close()


def test_the_active_controller_s_service_gone_is_a_fault(scheme1, events):
    """A controller gone with no bring-up to tell (one started by hand): its change_state service
    leaves the graph, and the supervisor, which looks for the active controller's service on its wall
    timer (every 0.05 s), faults naming it; the next step's state says so."""
    graph, nodes, fake, supervisor = scheme1
    assert graph.spin_until(lambda: supervisor.started)
    t0, t1 = 0, PERIOD_NS
    state = run_step(graph, fake, t0, odom_msg(t0, 0.0, 0.0, 0.0), reference_msg(t0, D, 0.0, 0.0, 0.0))
    assert state.status[0].level == DiagnosticStatus.OK
    position = nodes['position']
    graph.executor.remove_node(position)
    graph.nodes.remove(position)
    position.destroy_node()
    assert graph.spin_until(lambda: supervisor.supervisor.faulted, 2.0)
    state = run_step(graph, fake, t1, odom_msg(t1, 0.0, 0.0, 0.0), reference_msg(t1, D, 0.0, 0.0, 0.0))
    assert state.status[0].level == DiagnosticStatus.ERROR
    assert state.status[0].message == (
        "fault: controller 'position_controller' is gone: service /position_controller/change_state "
        'is no longer available')


def lose_first_request(client):
    """Make ``client``'s first request vanish on its way (never sent, never answered), as a request
    can be lost while discovery completes."""
    call_async = client.call_async
    calls = []

    def losing_the_first(request):
        calls.append(request)
        return rclpy.task.Future() if len(calls) == 1 else call_async(request)
    client.call_async = losing_the_first


def test_a_call_that_gets_no_answer_is_sent_again(events):
    """The supervisor's first request on every controller's change_state and get_parameters service is
    lost; it sends each again after 1 s without an answer, so the start-up completes (in about 4 s:
    four lost requests, one after the other) and the first step has a state."""
    graph, nodes, fake, supervisor = make_graph(events, timeout=5.0)
    try:
        for client in list(supervisor._change_state.values()) + list(supervisor._get_parameters.values()):
            lose_first_request(client)
        assert graph.spin_until(lambda: supervisor.started, 15.0)
        assert events == [('enable', 'heading_controller', False),
                          ('enable', 'position_controller', True)]
        assert nodes['position'].enabled and not nodes['heading'].enabled
        state = run_step(graph, fake, 0, odom_msg(0, 0.0, 0.0, 0.0), reference_msg(0, D, 0.0, 0.0, 0.0))
        assert state.status[0].level == DiagnosticStatus.OK, state.status[0].message
    finally:
        graph.close()


def test_a_start_up_call_never_answered_is_a_fault_that_says_what_was_sent(events):
    """Every request on the position controller's change_state vanishes: the start-up call, allowed
    three times service_timeout (1 s), is sent again every second and after 3 s of wall time is a
    start-up fault naming the service, the three requests sent and that the service was still
    offered (a lost answer, not a server gone)."""
    graph, nodes, fake, supervisor = make_graph(events, timeout=1.0)
    try:
        enable = supervisor._change_state['position_controller']
        sent = []

        def vanishing(request):
            sent.append(request)
            return rclpy.task.Future()
        enable.call_async = vanishing
        started = time.monotonic()
        assert graph.spin_until(lambda: supervisor.supervisor.faulted, 15.0)
        waited = time.monotonic() - started
        assert len(sent) == 3 and waited >= 3.0, (sent, waited)
        state = run_step(graph, fake, 0, odom_msg(0, 0.0, 0.0, 0.0), reference_msg(0, D, 0.0, 0.0, 0.0))
        assert state.status[0].message == (
            'fault: start-up: activate on position_controller: no answer from '
            '/position_controller/change_state within 3 s (3 requests sent; the service still '
            'offered)')
        assert not supervisor.started
    finally:
        graph.close()


def run_supervisor(*ros_args, timeout=60):
    files = ' '.join(f'--params-file config/{name}' for name in FILES)
    command = (f'source scripts/env.sh >/dev/null && exec ros2 run wmr_supervisor supervisor '
               f'--ros-args {files} ' + ' '.join(ros_args))
    return subprocess.run(['bash', '-c', command], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, env=dict(os.environ))


def test_edge_to_unknown_mode_exits_non_zero_naming_the_parameter():
    done = run_supervisor('-p supervisor:automaton.edge.corner.to:=nowhere')
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert "'automaton.edge.corner.to'" in lines[0] and "'nowhere'" in lines[0]
    assert 'Traceback' not in done.stderr


def test_an_error_in_a_step_ends_the_supervisor_with_status_1(scheme1):
    """A bug in the step (here the automaton core raising) must not leave a silent, stalled
    supervisor: it is logged and the node ends, its exit status 1."""
    graph, _, fake, supervisor = scheme1
    assert graph.spin_until(lambda: supervisor.started)

    def broken(stamp, signals):
        raise ZeroDivisionError('a bug in the automaton')

    supervisor.supervisor.step = broken
    fake.step(0, odom_msg(0, 0.0, 0.0, 0.0), reference_msg(0, D, 0.0, 0.0, 0.0))
    try:
        graph.spin_until(lambda: supervisor.crashed is not None, 10.0, 'the error')
    except ExternalShutdownException:
        pass  # the supervisor has shut its context down, as it does in a process of its own
    assert isinstance(supervisor.crashed, ZeroDivisionError)
    assert supervisor.exit_status() == 1
    assert not supervisor.context.ok()


def test_supervisor_without_controllers_exits_1_after_a_fault_state():
    graph = Graph(files=[])
    states = []
    listener = graph.add(Node, node_name='listener')
    listener.create_subscription(DiagnosticArray, 'supervisor/state', states.append, STEP_QOS)
    files = ' '.join(f'--params-file config/{name}' for name in FILES)
    command = ('source scripts/env.sh >/dev/null && exec ros2 run wmr_supervisor supervisor '
               f'--ros-args {files} -p supervisor:service_timeout:=6.0')  # discovery: up to ~3 s
    process = subprocess.Popen(['bash', '-c', command], cwd=ROOT, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        assert graph.spin_until(lambda: process.poll() is not None, timeout=30)
        graph.spin_until(lambda: states, timeout=1.0, what='a fault state')
    finally:
        if process.poll() is None:
            process.kill()
        graph.close()
    stderr = process.stderr.read()
    assert process.returncode == 1, stderr
    assert 'position_controller' in stderr and 'fault' in stderr and 'Traceback' not in stderr
    assert states, 'no fault state received'
    status = states[-1].status[0]
    assert status.level == DiagnosticStatus.ERROR and 'position_controller' in status.message
