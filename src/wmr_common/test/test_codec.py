"""The message codec (wmr_common.codec) against the interface contract of docs/architecture.md."""
import math
import pathlib
import sys

import pytest
from builtin_interfaces.msg import Time
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectoryPoint

from wmr_common.codec import (CodecError, SupervisorState, WheelPair, clock_bytes, decode_events,
                              decode_handover, decode_odom, decode_path, decode_reference,
                              decode_supervisor_state, decode_torque_command, decode_wheel_angles,
                              decode_wheel_states, encode_events, encode_handover,
                              encode_supervisor_state, event_status, leading_stamp_ns, odom_bytes,
                              reference_bytes, reference_progress_ns, set_stamp, stamp_ns,
                              stamp_seconds, torque_command_bytes, wheel_states_bytes)
from wmr_common.conventions import Reference, yaw_to_quaternion

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[3] / 'test'))
from typed_encoders import (encode_odom, encode_reference, encode_torque_command,  # noqa: E402 (after its path)
                            encode_wheel_states, supervisor_state_message)


def test_stamps_are_integer_nanoseconds_and_seconds_are_ns_times_1e_9():
    stamp = set_stamp(Time(), 2_000_000_123)
    assert (stamp.sec, stamp.nanosec) == (2, 123)
    assert stamp_ns(stamp) == 2_000_000_123
    k, period_ns = 7, 1_000_000  # the offline runner's time of step k is k * period_ns * 1e-9
    assert stamp_seconds(set_stamp(Time(), k * period_ns)) == k * period_ns * 1e-9


def test_the_stamp_of_a_serialised_clock_or_header_is_read_without_deserialising():
    from rosgraph_msgs.msg import Clock
    for ns in (0, 1_000_000, 1_999_999_999, 123 * 1_000_000_000 + 456):
        msg = Clock()
        set_stamp(msg.clock, ns)
        assert leading_stamp_ns(serialize_message(msg)) == ns
    state = encode_supervisor_state(SupervisorState(3_000_000, 'track', 'c', 'track', 'c', False))
    assert leading_stamp_ns(state) == 3_000_000
    with pytest.raises(CodecError):
        leading_stamp_ns(b'\x00\x01\x00\x00')


def test_odom_carries_the_pose_of_p_o_and_the_body_twist():
    yaw = 2.5
    fields = (1.0, -2.0, *yaw_to_quaternion(yaw), 0.7, -0.3)
    msg = encode_odom(5_000_000, fields)
    assert (msg.header.frame_id, msg.child_frame_id) == ('odom', 'base_link')
    assert (msg.pose.pose.position.x, msg.pose.pose.position.y) == (1.0, -2.0)
    assert (msg.twist.twist.linear.x, msg.twist.twist.angular.z) == (0.7, -0.3)
    m = decode_odom(msg)
    assert (m.stamp, m.x, m.y, m.v, m.omega) == (0.005, 1.0, -2.0, 0.7, -0.3)
    assert m.yaw == pytest.approx(yaw, abs=1e-15)
    assert encode_odom(6_000_000, fields, msg) is msg  # a node's message is reused


def test_reference_round_trip_keeps_every_field_and_the_progress():
    ref = Reference(1.0, 2.0, -1.0, 0.5, 0.25, 0.1, -0.2, 0.3, 0.4, stamp=0.0, progress=0.0)
    msg = encode_reference(3_000_000, 2_000_000, ref)
    assert msg.header.frame_id == 'odom' and msg.joint_names == ['reference']
    assert reference_progress_ns(msg) == 2_000_000
    back = decode_reference(msg)
    assert back.stamp == 0.003 and back.progress == 0.002
    assert (back.x, back.y, back.vx, back.vy, back.yaw_rate, back.ax, back.ay, back.yaw_accel) == (
        1.0, 2.0, 0.5, 0.25, 0.1, -0.2, 0.3, 0.4)
    assert back.yaw == pytest.approx(-1.0, abs=1e-15)


@settings(max_examples=60)
@given(frame=st.text(max_size=7), child=st.text(max_size=9),
       values=st.lists(st.floats(allow_nan=False, width=64), min_size=8, max_size=8),
       ns=st.integers(min_value=0, max_value=10**12))
def test_odom_bytes_decode_to_the_numbers_of_the_typed_message(frame, child, values, ns):
    """The raw decoder against rclpy's own serialiser: any frame names (they shift the alignment
    of everything after them), any numbers, bit for bit."""
    msg = encode_odom(ns, values)
    msg.header.frame_id, msg.child_frame_id = frame, child
    msg.pose.covariance = [float(i) for i in range(36)]
    msg.twist.twist.linear.y = 7.0  # fields the decoder skips
    assert decode_odom(serialize_message(msg)) == decode_odom(msg)


@settings(max_examples=60)
@given(frame=st.text(max_size=7), joints=st.lists(st.text(max_size=5), max_size=3),
       values=st.lists(st.floats(allow_nan=False, width=64), min_size=10, max_size=10),
       ns=st.integers(min_value=0, max_value=10**12), progress=st.integers(min_value=0, max_value=10**12))
def test_reference_bytes_decode_to_the_numbers_of_the_typed_message(frame, joints, values, ns, progress):
    ref = Reference(*values[:9], stamp=0.0, progress=0.0)
    msg = encode_reference(ns, progress, ref)
    msg.header.frame_id, msg.joint_names = frame, joints
    msg.points[0].transforms.append(msg.points[0].transforms[0])  # a second one, skipped
    assert decode_reference(serialize_message(msg)) == decode_reference(msg)
    assert reference_progress_ns(serialize_message(msg)) == progress
    bare = MultiDOFJointTrajectoryPoint()  # the progress alone (as the monitor reads it)
    set_stamp(bare.time_from_start, progress)
    msg.points = [bare]
    assert reference_progress_ns(serialize_message(msg)) == progress
    with pytest.raises(CodecError):
        decode_reference(serialize_message(msg))
    msg.points = []
    with pytest.raises(CodecError):
        decode_reference(serialize_message(msg))


@settings(max_examples=60)
@given(values=st.lists(st.floats(allow_nan=False, width=64), min_size=12, max_size=12),
       ns=st.integers(min_value=0, max_value=10**12), progress=st.integers(min_value=0, max_value=10**12))
def test_the_bytes_a_node_publishes_are_the_typed_message_serialised(values, ns, progress):
    """What the plant, the generator and the controllers publish, serialised by the codec,
    deserialises with rclpy to the message the typed encoder builds: every field, bit for bit
    (their padding is zero, where rclpy's serialiser leaves whatever was in its buffer)."""
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from trajectory_msgs.msg import MultiDOFJointTrajectory as Trajectory
    v = values
    clock = Clock()
    set_stamp(clock.clock, ns)
    assert deserialize_message(clock_bytes(ns), Clock) == clock
    odom = v[:8]
    assert deserialize_message(odom_bytes(ns, odom), Odometry) == encode_odom(ns, odom)
    ref = Reference(*v[:9], stamp=0.0, progress=0.0)
    assert (deserialize_message(reference_bytes(ns, progress, ref), Trajectory)
            == encode_reference(ns, progress, ref))
    wheels = (v[0:2], v[2:4], v[4:6])
    assert (deserialize_message(wheel_states_bytes(ns, *wheels), JointState)
            == encode_wheel_states(ns, *wheels))
    assert (deserialize_message(torque_command_bytes(ns, v[6], v[7]), JointState)
            == encode_torque_command(ns, v[6], v[7]))
    assert leading_stamp_ns(odom_bytes(ns, odom)) == ns
    # read back (the graph's own layouts, in one unpack) as the typed messages read
    assert decode_odom(odom_bytes(ns, odom)) == decode_odom(encode_odom(ns, odom))
    assert (decode_reference(reference_bytes(ns, progress, ref))
            == decode_reference(encode_reference(ns, progress, ref)))
    assert reference_progress_ns(reference_bytes(ns, progress, ref)) == progress
    assert (decode_wheel_states(wheel_states_bytes(ns, *wheels))
            == decode_wheel_states(encode_wheel_states(ns, *wheels)))
    if math.isfinite(v[6]) and math.isfinite(v[7]):
        assert decode_torque_command(torque_command_bytes(ns, v[6], v[7])) == (ns, v[6], v[7])


def test_a_message_of_the_plant_s_size_with_its_joints_swapped_is_read_right_first():
    """The one-unpack reading of the graph's own layouts checks the strings, not only the size:
    the joints swapped, with their values, give a message of the same length."""
    plant = wheel_states_bytes(3, (1.0, 2.0), (3.0, 4.0), (5.0, 6.0))
    swapped = JointState(name=['left_wheel_joint', 'right_wheel_joint'], position=[2.0, 1.0],
                         velocity=[4.0, 3.0], effort=[6.0, 5.0])
    set_stamp(swapped.header.stamp, 3)
    data = serialize_message(swapped)
    assert len(data) == len(plant) and data != plant
    assert decode_wheel_states(data) == decode_wheel_states(plant) == (
        WheelPair(3.0, 4.0), WheelPair(5.0, 6.0))
    command = JointState(name=['left_wheel_joint', 'right_wheel_joint'], effort=[-1.0, 1.0])
    set_stamp(command.header.stamp, 3)
    assert decode_torque_command(serialize_message(command)) == (3, 1.0, -1.0)


def test_wheel_messages_are_read_right_first_whatever_the_joint_order():
    msg = encode_wheel_states(0, (1.0, 2.0), (3.0, 4.0), (5.0, 6.0))
    assert list(msg.name) == ['right_wheel_joint', 'left_wheel_joint']
    rates, efforts = decode_wheel_states(msg)
    assert (rates.right, rates.left, efforts.right, efforts.left) == (3.0, 4.0, 5.0, 6.0)
    swapped = JointState(name=['left_wheel_joint', 'right_wheel_joint'], effort=[-1.0, 1.0])
    set_stamp(swapped.header.stamp, 42)
    assert decode_torque_command(swapped) == (42, 1.0, -1.0)
    cmd = encode_torque_command(7, 0.5, -0.5)
    assert decode_torque_command(cmd) == (7, 0.5, -0.5)
    # the angles, typed and as the plant's bytes, either order
    assert decode_wheel_angles(encode_wheel_states(9, (1.0, 2.0), (0, 0), (0, 0))) == (9, WheelPair(1.0, 2.0))
    assert decode_wheel_angles(wheel_states_bytes(9, (1.0, 2.0), (0, 0), (0, 0))) == (9, WheelPair(1.0, 2.0))
    swapped = JointState(name=['left_wheel_joint', 'right_wheel_joint'], position=[-1.0, 1.0])
    set_stamp(swapped.header.stamp, 5)
    assert decode_wheel_angles(serialize_message(swapped)) == (5, WheelPair(1.0, -1.0))
    with pytest.raises(CodecError):
        decode_wheel_angles(JointState(name=['right_wheel_joint', 'left_wheel_joint']))


@pytest.mark.parametrize('names, effort, reason', [
    (['right_wheel_joint'], [1.0], 'joints'),
    (['right_wheel_joint', 'right_wheel_joint'], [1.0, 1.0], 'joints'),
    (['right_wheel_joint', 'caster'], [1.0, 1.0], 'joints'),
    (['right_wheel_joint', 'left_wheel_joint'], [1.0], 'effort'),
    (['right_wheel_joint', 'left_wheel_joint'], [math.nan, 1.0], 'not_finite'),
    (['right_wheel_joint', 'left_wheel_joint'], [1.0, math.inf], 'not_finite'),
])
def test_a_command_that_must_not_be_integrated_is_refused_with_its_reason(names, effort, reason):
    for msg in (JointState(name=names, effort=effort),
                serialize_message(JointState(name=names, effort=effort))):  # as the plant takes it
        with pytest.raises(CodecError) as caught:
            decode_torque_command(msg)
        assert caught.value.reason == reason


@settings(max_examples=60)
@given(frame=st.text(max_size=7), order=st.booleans(), extra=st.lists(st.floats(width=64), max_size=3),
       values=st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=4,
                       max_size=4),
       ns=st.integers(min_value=0, max_value=10**12))
def test_joint_state_bytes_decode_to_the_numbers_of_the_typed_message(frame, order, extra, values, ns):
    """The raw JointState reader against rclpy's serialiser: any frame name and any number of
    positions (they shift the alignment of what follows), either joint order, bit for bit."""
    names = ['right_wheel_joint', 'left_wheel_joint'][::1 if order else -1]
    msg = JointState(name=names, position=extra, velocity=values[:2], effort=values[2:])
    msg.header.frame_id = frame
    set_stamp(msg.header.stamp, ns)
    data = serialize_message(msg)
    assert decode_wheel_states(data) == decode_wheel_states(msg)
    assert decode_torque_command(data) == decode_torque_command(msg)
    assert decode_torque_command(data)[0] == ns
    with pytest.raises(CodecError):
        decode_wheel_states(data[:40])  # truncated within the names


def test_supervisor_state_writes_the_contract_keys_and_reads_back_exactly():
    v = 0.1 + 0.2  # a float whose text must read back to the same bits
    transition = {'stamp': 0.004, 'source': 'track', 'target': 'turn', 'edge': 'corner',
                  'guard': ['reference_heading_rate > 10.0', 'mlf'], 'v_end': v,
                  'v_prev_end': None, 'mlf_held': True}
    state = SupervisorState(4_000_000, 'track', 'position_controller', 'turn',
                            'heading_controller', True, {'track': v, 'turn': 2.0},
                            {'speed': 0.5, 'V': v}, transition)
    msg = supervisor_state_message(state)
    # the bytes the supervisor sends are this message (CDR padding bytes are unspecified)
    assert deserialize_message(encode_supervisor_state(state), DiagnosticArray) == msg
    assert len(encode_supervisor_state(state)) == len(serialize_message(msg))  # no trailing padding
    status = msg.status[0]
    assert (status.name, status.hardware_id, status.message) == ('supervisor', 'wmr', 'track')
    assert status.level == DiagnosticStatus.OK
    assert [kv.key for kv in status.values][:5] == ['mode', 'controller', 'next_mode',
                                                    'next_controller', 'reference_held']
    keys = {kv.key: kv.value for kv in status.values}
    assert keys['V.track'] == repr(v) and keys['signal.speed'] == '0.5'
    assert keys['mlf.v_prev_end'] == 'none' and keys['mlf.held'] == 'true'
    assert keys['transition.guard'] == 'reference_heading_rate > 10.0; mlf'
    assert decode_supervisor_state(msg) == state
    assert decode_supervisor_state(encode_supervisor_state(state)) == state  # as a raw subscriber


@pytest.mark.parametrize('reason', ['activate on heading_controller: refused',
                                    'r\u00e9ponse \u2014 refus\u00e9e'])  # UTF-8: more bytes than characters
def test_a_fault_state_is_level_error_with_its_reason(reason):
    state = SupervisorState(0, 'turn', 'heading_controller', 'turn', 'none', False, fault=reason)
    msg = supervisor_state_message(state)
    assert deserialize_message(encode_supervisor_state(state), DiagnosticArray) == msg
    assert msg.status[0].message == 'fault: ' + reason
    assert msg.status[0].level == DiagnosticStatus.ERROR
    assert decode_supervisor_state(msg) == state
    assert decode_supervisor_state(DiagnosticArray()) is None
    assert decode_supervisor_state(serialize_message(DiagnosticArray())) is None


def test_a_hand_over_names_the_step_and_the_controller():
    """/supervisor/handover (docs/architecture.md): one status ``handover``, hardware_id ``wmr``,
    level OK, message the controller, keys next_mode and next_controller; read typed or as bytes."""
    msg = encode_handover(2_500_000_000, 'turn', 'heading_controller')
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (2, 500_000_000)
    [status] = msg.status
    assert (status.name, status.hardware_id, status.message) == ('handover', 'wmr',
                                                                 'heading_controller')
    assert status.level == DiagnosticStatus.OK
    assert [(kv.key, kv.value) for kv in status.values] == [
        ('next_mode', 'turn'), ('next_controller', 'heading_controller')]
    assert decode_handover(msg) == decode_handover(serialize_message(msg)) == (
        2_500_000_000, 'heading_controller')
    assert decode_handover(encode_handover(0, 'track', 'none')) == (0, 'none')
    assert decode_handover(DiagnosticArray()) is None
    # a /supervisor/state is not a hand-over
    state = SupervisorState(0, 'track', 'position_controller', 'track', 'position_controller', False)
    assert decode_handover(supervisor_state_message(state)) is None


def test_path_and_events():
    path = Path()
    for x, t in ((0.0, 0.0), (1.0, 1.0), (1.0, 2.5)):
        pose = PoseStamped()
        pose.pose.position.x = x
        set_stamp(pose.header.stamp, round(t * 1e9))
        path.poses.append(pose)
    info = decode_path(path)
    assert info.goal == (1.0, 0.0) and info.duration == 2.5 and info.progress == (0.0, 1.0, 2.5)
    with pytest.raises(CodecError):
        decode_path(Path())
    msg = encode_events(5, [event_status('corner', 'c', {'index': '0', 'x': 3.0,
                                                          'next_corner_progress': 'none'})])
    assert decode_events(msg) == [('corner', {'index': 0.0, 'x': 3.0, 'next_corner_progress': None})]
