"""The plant node in lockstep, in one process with a scripted controller and supervisor (test/graph.py):
stepping, validation of commands, the lockstep timeouts, publish counts, real time."""
import math
import sys
from pathlib import Path

import pytest
from rclpy.executors import ExternalShutdownException
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from wmr_common.codec import stamp_ns
from wmr_common.conventions import LEFT_WHEEL_JOINT, RIGHT_WHEEL_JOINT
from wmr_common.node_support import STEP_QOS
from wmr_common.params import ConfigError, load_parameter_files, validate
from wmr_common.shared import SHARED
from wmr_dynamics_sim.model import odom_fields
from wmr_dynamics_sim.plant_config import PLANT_SCHEMA, PlantConfig
from wmr_dynamics_sim.plant_node import PlantNode

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / 'test'))
from wmr_common.graph import Graph
from wmr_common.params import default_config_dir
CONFIG = Path(default_config_dir())

PERIOD = load_parameter_files([str(CONFIG / 'robot.yaml')], 'plant')['control_period']
T_NS = round(PERIOD * 1e9)  # control period of config/robot.yaml [ns]



def torque_of(step: int) -> tuple[float, float]:
    """The scripted controller's torques for a step (distinct per step, so that a step integrated
    with the wrong command shows)."""
    return 0.02 + 0.001 * (step % 7), 0.015 - 0.0005 * (step % 5)


def joint_state(stamp, names, effort) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.effort = [float(e) for e in effort]
    return msg


class ScriptedGraph(Node):
    """Stands in for the controller and the supervisor: on each /odom it runs ``script(step, stamp)``,
    which returns the messages to send (JointState commands and supervisor DiagnosticArrays). It
    records everything the plant publishes."""

    def __init__(self, script, **kwargs):
        super().__init__('scripted_graph', **kwargs)
        self.script = script
        self.odom, self.clock, self.wheels = [], [], []
        self.command_pub = self.create_publisher(JointState, '/wheel_torque_cmd', STEP_QOS)
        self.state_pub = self.create_publisher(DiagnosticArray, '/supervisor/state', STEP_QOS)
        self.create_subscription(Odometry, '/odom', self._on_odom, STEP_QOS)
        self.create_subscription(ClockMsg, '/clock', self.clock.append, STEP_QOS)
        self.create_subscription(JointState, '/wheel_states', self.wheels.append, STEP_QOS)

    def _on_odom(self, msg):
        self.odom.append(msg)
        step = stamp_ns(msg.header.stamp) // T_NS
        for out in self.script(step, msg.header.stamp):
            (self.command_pub if isinstance(out, JointState) else self.state_pub).publish(out)


def supervisor_state(stamp) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name='supervisor', message='track',
                                   hardware_id='wmr')]
    return msg


def good(step, stamp):
    return [joint_state(stamp, (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT), torque_of(step)),
            supervisor_state(stamp)]


def plant_config(**overrides) -> PlantConfig:
    values = load_parameter_files([str(CONFIG / 'robot.yaml'), str(CONFIG / 'scenario.yaml'),
                                   str(CONFIG / 'plant.yaml')], 'plant')
    values.update(overrides)
    return PlantConfig.from_values(validate(PLANT_SCHEMA + SHARED, values, 'plant', ()))


def expected_odom(torques, **overrides):
    """The /odom fields the plant must publish at each step for the torques applied per step."""
    cfg = plant_config(**overrides)
    integrator = cfg.integrator()
    state = cfg.initial
    out = [odom_fields(cfg.robot, state)]
    for tau in torques:
        state = integrator.step(state, *tau)
        out.append(odom_fields(cfg.robot, state))
    return out


def fields_of(msg: Odometry):
    p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    return p.x, p.y, q.x, q.y, q.z, q.w, tw.linear.x, tw.angular.z


def run(tmp_path, script, steps, timeout=30.0, **plant_overrides):
    """Run the plant with ``script`` answering steps 0 .. steps - 1; return once the plant has
    published step ``steps`` (where it then waits) and every message has been received."""
    graph = Graph(tmp_path, overrides={'plant': plant_overrides} if plant_overrides else None)

    def until_steps(step, stamp):
        return script(step, stamp) if step < steps else []

    try:
        scripted = graph.add(ScriptedGraph, script=until_steps)
        plant = graph.add(PlantNode)
        graph.spin_until(lambda: plant.step >= steps and len(scripted.odom) > steps
                         and len(scripted.clock) > steps and len(scripted.wheels) > steps,
                         timeout, f'{steps} steps')
        return plant, scripted
    finally:
        graph.close()


def test_lockstep_steps_exactly_and_integrates_each_command(tmp_path):
    plant, seen = run(tmp_path, good, 200)
    n = len(seen.odom)
    assert n >= 201
    # stamps are exact multiples of the period, one message per step, in order
    for k, msg in enumerate(seen.odom):
        ns = stamp_ns(msg.header.stamp)
        assert ns == k * T_NS
        assert msg.header.frame_id == 'odom' and msg.child_frame_id == 'base_link'
    assert [stamp_ns(c.clock) for c in seen.clock[:n]] == [k * T_NS for k in range(n)]
    # bit-identical to the core integrated with the same torques
    expected = expected_odom([torque_of(k) for k in range(n - 1)])
    assert [fields_of(m) for m in seen.odom] == expected
    # effort of /wheel_states = the torque applied over the period that just ended
    assert list(seen.wheels[0].effort) == [0.0, 0.0]
    for k in range(1, n):
        assert tuple(seen.wheels[k].effort) == torque_of(k - 1)
        assert list(seen.wheels[k].name) == [RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT]
    assert plant.command_timeouts == 0 and plant.supervisor_missing == 0
    assert sum(plant.invalid_commands.values()) == 0 and plant.duplicate_commands == 0


def test_publish_counts_match_what_subscribers_receive(tmp_path):
    plant, seen = run(tmp_path, good, 100)
    counts = plant.publish_counts
    assert counts['/clock'] == counts['/odom'] == counts['/wheel_states'] == plant.step + 1
    assert (len(seen.clock), len(seen.odom), len(seen.wheels)) == (
        counts['/clock'], counts['/odom'], counts['/wheel_states'])
    assert f'{plant.step} steps' in plant.summary()


def test_a_publish_that_fails_mid_step_is_not_counted(tmp_path):
    """At shutdown rclpy invalidates the context from its signal thread, so a step's publishes can
    fail part-way. The counts are what was published: here /wheel_states' publisher is gone, /clock
    and /odom of step 0 go out again, the wheel publish raises and only it stays uncounted."""
    graph = Graph(tmp_path)
    try:
        scripted = graph.add(ScriptedGraph, script=lambda step, stamp: [])
        plant = graph.add(PlantNode)
        graph.spin_until(lambda: scripted.odom and scripted.wheels, 10.0, 'step 0')
        plant.destroy_publisher(plant._wheel_pub)
        with pytest.raises(InvalidHandle):
            plant._publish_step()
        graph.spin_until(lambda: len(scripted.odom) == 2, 10.0, 'the second /odom')
        graph.spin_for(0.2)
        assert plant.publish_counts == {'/clock': 2, '/odom': 2, '/wheel_states': 1}
        assert (len(scripted.clock), len(scripted.odom), len(scripted.wheels)) == (2, 2, 1)
    finally:
        graph.close()


def test_joint_order_does_not_matter(tmp_path):
    def swapped(step, stamp):
        tau_r, tau_l = torque_of(step)
        return [joint_state(stamp, (LEFT_WHEEL_JOINT, RIGHT_WHEEL_JOINT), (tau_l, tau_r)),
                supervisor_state(stamp)]

    plant, seen = run(tmp_path, swapped, 20)
    n = len(seen.odom)
    assert [fields_of(m) for m in seen.odom] == expected_odom([torque_of(k) for k in range(n - 1)])
    assert sum(plant.invalid_commands.values()) == 0


def test_invalid_commands_are_counted_and_never_integrated(tmp_path):
    nan = float('nan')

    def hostile(step, stamp):
        tau = torque_of(step)
        return [
            joint_state(stamp, (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT), (nan, 0.0)),
            joint_state(stamp, (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT), (math.inf, 0.0)),
            joint_state(stamp, ('right_wheel', 'left_wheel'), (5.0, 5.0)),
            joint_state(stamp, (RIGHT_WHEEL_JOINT, RIGHT_WHEEL_JOINT), (5.0, 5.0)),
            joint_state(stamp, (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT, 'caster'), (5.0, 5.0, 0.0)),
            joint_state(stamp, (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT), (5.0,)),
            joint_state(stamp, (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT), tau),
            supervisor_state(stamp),
        ]

    steps = 30
    plant, seen = run(tmp_path, hostile, steps)
    n = plant.step
    assert [fields_of(m) for m in seen.odom[:n + 1]] == expected_odom([torque_of(k) for k in range(n)])
    bad = plant.invalid_commands
    assert bad['not_finite'] == 2 * n
    assert bad['joints'] == 3 * n
    assert bad['effort'] == n
    assert bad['future_stamp'] == 0
    assert plant.command_timeouts == 0
    assert plant.failure is None


def test_a_command_stamped_in_the_future_stops_the_run_as_another_graphs(tmp_path):
    """No controller of the graph can answer a step the plant has not published: a command
    stamped one step ahead comes from another graph's nodes. The plant counts it, never integrates
    it, and stops the run (its context shut down) saying why."""
    def from_elsewhere(step, stamp):
        ahead = type(stamp)(sec=stamp.sec, nanosec=stamp.nanosec + 1_000_000)
        if step < 3:
            return [joint_state(stamp, (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT), torque_of(step)),
                    supervisor_state(stamp)]
        return [joint_state(ahead, (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT), (5.0, 5.0))]

    graph = Graph(tmp_path)
    try:
        graph.add(ScriptedGraph, script=from_elsewhere)
        plant = graph.add(PlantNode)
        try:
            graph.spin_until(lambda: plant.failure is not None, 20.0, 'the plant to stop the run')
        except ExternalShutdownException:
            pass  # the context the plant shut down ends the spin
        assert plant.step == 3 and plant.invalid_commands['future_stamp'] >= 1
        assert 'another graph runs on ROS_DOMAIN_ID' in plant.failure
        assert 'in the future of the pending step t = 0.003 s' in plant.failure
        assert not graph.context.ok()
    finally:
        graph.close()


def test_a_step_needs_both_inputs_and_takes_the_first_valid_command(tmp_path):
    """Driven through the callbacks directly: the order of messages on two topics is up to the
    executor, so this is where the order is exact."""
    graph = Graph(tmp_path)
    try:
        plant = graph.add(PlantNode)
        stamp = Time()
        names = (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT)
        plant._on_command(serialize_message(joint_state(stamp, names, (0.01, 0.02))))  # raw
        plant._on_command(serialize_message(joint_state(stamp, names, (5.0, 5.0))))
        assert plant.step == 0 and plant.duplicate_commands == 1
        plant._on_supervisor_state(serialize_message(supervisor_state(Time())))  # as received, raw
        assert plant.step == 1
        assert list(plant._applied) == [0.01, 0.02]
        # the supervisor state alone does not advance either
        stamp = Time(sec=0, nanosec=T_NS)
        plant._on_supervisor_state(serialize_message(supervisor_state(stamp)))
        assert plant.step == 1
        plant._on_command(serialize_message(joint_state(stamp, names, (0.03, 0.04))))
        assert plant.step == 2 and list(plant._applied) == [0.03, 0.04]
    finally:
        graph.close()


def test_stale_command_answers_no_step(tmp_path):
    def stale(step, stamp):
        out = [supervisor_state(stamp)]
        if step >= 1:  # the command for the previous step, then this one
            previous = type(stamp)(sec=(step - 1) * T_NS // 10**9, nanosec=(step - 1) * T_NS % 10**9)
            out.append(joint_state(previous, (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT), (5.0, 5.0)))
        out.append(joint_state(stamp, (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT), torque_of(step)))
        return out

    plant, seen = run(tmp_path, stale, 20)
    n = plant.step
    assert [fields_of(m) for m in seen.odom[:n + 1]] == expected_odom([torque_of(k) for k in range(n)])
    assert plant.invalid_commands['stale_stamp'] == n - 1  # steps 1 .. n - 1 each sent one


def test_zero_torque_after_lockstep_timeout(tmp_path):
    silent_from = 5

    def stops_commanding(step, stamp):
        if step < silent_from:
            return good(step, stamp)
        return [supervisor_state(stamp)]

    timeout = 0.3
    plant, seen = run(tmp_path, stops_commanding, silent_from + 3, timeout=20.0,
                      lockstep_timeout=timeout)
    assert plant.command_timeouts == plant.step - silent_from
    assert plant.supervisor_missing == 0
    for k in range(silent_from + 1, plant.step + 1):
        assert list(seen.wheels[k].effort) == [0.0, 0.0]
    torques = [torque_of(k) for k in range(silent_from)] + [(0.0, 0.0)] * (plant.step - silent_from)
    assert [fields_of(m) for m in seen.odom[:plant.step + 1]] == expected_odom(torques)


def test_proceeds_without_the_supervisor_after_lockstep_timeout(tmp_path):
    def no_supervisor(step, stamp):
        return [joint_state(stamp, (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT), torque_of(step))]

    plant, seen = run(tmp_path, no_supervisor, 3, timeout=20.0, lockstep_timeout=0.3)
    assert plant.supervisor_missing == plant.step
    assert plant.command_timeouts == 0
    # the command that arrived was applied
    assert [fields_of(m) for m in seen.odom[:plant.step + 1]] == expected_odom(
        [torque_of(k) for k in range(plant.step)])


def test_first_step_waits_for_the_graph(tmp_path):
    graph = Graph(tmp_path, overrides={'plant': {'lockstep_timeout': 0.1}})
    try:
        plant = graph.add(PlantNode)
        graph.spin_for(0.5)  # nobody publishes commands or states: no timeout at step 0
        assert plant.step == 0 and plant.command_timeouts == 0
        graph.add(ScriptedGraph, script=good)
        graph.spin_until(lambda: plant.step >= 10, 10.0, 'ten steps')
        assert plant.command_timeouts == 0
    finally:
        graph.close()


def test_real_time_holds_the_previous_torque_then_zero(tmp_path):
    """Real time at 0.5x: commands stop after step 10; the previous torque is held (deadline misses)
    until command_timeout of simulated time, then zero torque."""
    stop = 10

    def stops(step, stamp):
        return good(step, stamp) if step < stop else [supervisor_state(stamp)]

    timeout_steps = 10
    plant, seen = run(tmp_path, stops, stop + 40, timeout=20.0, realtime_factor=0.5,
                      command_timeout=timeout_steps * PERIOD)
    assert plant.deadline_misses >= plant.step - stop
    efforts = [tuple(w.effort) for w in seen.wheels]
    # step `stop` has no command: the torque of the step before is held ...
    assert efforts[stop + 1] == efforts[stop] != (0.0, 0.0)
    # ... until command_timeout after the last valid command, then zero
    assert all(e == (0.0, 0.0) for e in efforts[stop + timeout_steps + 1:plant.step + 1])
    assert plant.command_timeouts == 0


def test_real_time_applies_the_newest_late_command(tmp_path):
    """Real time at 0.5x: from step 10 on each command comes a step late (stamped with the step
    before the one just published). Each tick is a deadline miss, but the torque applied is that
    newest late command, not the held one, and never zero; an older one is refused as stale."""
    late_from = 10
    sent = {}

    def late(step, stamp):
        if step < late_from:
            return good(step, stamp)
        previous = step - 1
        sent[previous] = torque_of(previous)
        ns = previous * T_NS
        out = [joint_state(Time(sec=ns // 10**9, nanosec=ns % 10**9),
                           (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT), torque_of(previous))]
        if step == late_from + 5:  # and one older than the torque held: refused
            ns = (previous - 3) * T_NS
            out.append(joint_state(Time(sec=ns // 10**9, nanosec=ns % 10**9),
                                   (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT), (9.0, 9.0)))
        return out + [supervisor_state(stamp)]

    steps = late_from + 30
    plant, seen = run(tmp_path, late, steps, timeout=20.0, realtime_factor=0.5,
                      command_timeout=5 * PERIOD)
    applied = {(w.header.stamp.sec * 10**9 + w.header.stamp.nanosec) // T_NS: tuple(w.effort)
               for w in seen.wheels}
    # the effort published at step k + 1 is the torque applied over step k
    late_applied = [k for k in range(late_from, steps - 1)
                    if applied.get(k + 1) == tuple(sent.get(k - 1, (None,)))]
    assert len(late_applied) >= 20, (late_applied, plant.late_commands)
    assert all(applied[k + 1] != (0.0, 0.0) for k in range(late_from, steps - 1))
    assert (9.0, 9.0) not in applied.values()
    assert plant.late_commands >= 20 and plant.deadline_misses >= 20
    assert plant.invalid_commands['stale_stamp'] >= 1
    assert plant.command_timeouts == 0


def test_bad_parameters_are_refused_before_anything_runs(tmp_path):
    with pytest.raises(ConfigError, match='physics_substep'):
        graph = Graph(tmp_path, overrides={'plant': {'physics_substep': 0.003}})
        try:
            graph.add(PlantNode)
        finally:
            graph.close()
    with pytest.raises(ConfigError, match='frobnicate'):
        graph = Graph(tmp_path, overrides={'plant': {'frobnicate': 1.0}})
        try:
            graph.add(PlantNode)
        finally:
            graph.close()


def test_the_robot_description_reaches_a_subscriber_that_comes_later(tmp_path):
    """/robot_description as robot_state_publisher offers it (reliable, transient local, depth 1):
    one std_msgs/String with the URDF of config/robot.yaml, received by a subscription made after
    it was published (as the recorder's or a viewer's)."""
    import xml.etree.ElementTree as ET

    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    from wmr_common.urdf import robot_urdf

    graph = Graph(tmp_path)
    try:
        plant = graph.add(PlantNode)
        late = graph.add(Node, node_name='late_viewer')
        received = []
        graph.spin_until(lambda: late.get_publishers_info_by_topic('/robot_description'), 10.0,
                         'the publisher discovered')
        late.create_subscription(String, '/robot_description', received.append, QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        graph.spin_until(lambda: received, 10.0, '/robot_description')
        (offered,) = late.get_publishers_info_by_topic('/robot_description')
        assert offered.qos_profile.reliability == ReliabilityPolicy.RELIABLE
        assert offered.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        # (the depth is not announced in discovery: rmw reports 0)
        assert len(received) == 1
        assert received[0].data == robot_urdf(plant_config().robot)
        robot = load_parameter_files([str(CONFIG / 'robot.yaml')], 'plant')
        joint = ET.fromstring(received[0].data).find("joint[@name='left_wheel_joint']/origin")
        assert [float(v) for v in joint.get('xyz').split()] == [0.0, robot['robot.b'],
                                                                robot['robot.r']]
        assert plant.step == 0  # published at start-up, before any step
    finally:
        graph.close()
