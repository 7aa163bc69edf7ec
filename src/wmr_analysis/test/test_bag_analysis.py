"""Reading a bag into the per-step record: a small bag of typed messages serialised by rclpy (as
any publisher's would be), read back number for number; and a damaged message refused with one
line."""
import math
import subprocess
import sys

import pytest
from rclpy.serialization import serialize_message

from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Transform, Twist
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from wmr_analysis.bag_analysis import load_run
from wmr_common.codec import event_status
from wmr_bag.definitions import installed_lookup, message_definition
from wmr_bag.errors import BagReadError
from wmr_bag.writer import BagWriter

NS = 1_000_000  # 1 ms steps
TYPES = {'/odom': 'nav_msgs/msg/Odometry', '/reference': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
         '/reference_path': 'nav_msgs/msg/Path', '/wheel_states': 'sensor_msgs/msg/JointState',
         '/supervisor/state': 'diagnostic_msgs/msg/DiagnosticArray',
         '/reference_events': 'diagnostic_msgs/msg/DiagnosticArray'}


def stamped(msg, k):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * NS, 1_000_000_000)
    return msg


def odom(k):
    msg = stamped(Odometry(), k)
    msg.pose.pose.position.x, msg.pose.pose.position.y = 0.5 * k, -0.25 * k
    half = 0.1 * k / 2  # yaw 0.1 k
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(half), math.cos(half)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = 0.01 * k, -0.02 * k
    msg.pose.covariance = [float(i) for i in range(36)]  # ignored, but in the bytes
    return msg


def reference(k):
    msg = stamped(MultiDOFJointTrajectory(), k)
    msg.header.frame_id, msg.joint_names = 'odom', ['reference']
    pose = Transform()
    pose.translation.x, pose.translation.y = 1.0 + k, 2.0 + k
    pose.rotation.w = 1.0
    point = MultiDOFJointTrajectoryPoint(transforms=[pose], velocities=[Twist()],
                                         accelerations=[Twist()])
    point.time_from_start = Duration(sec=0, nanosec=k * NS // 2)  # progress: half the time
    msg.points = [point]
    return msg


def wheel_states(k):
    msg = stamped(JointState(), k)
    msg.name = ['left_wheel_joint', 'right_wheel_joint']  # the reader orders them by name
    msg.position, msg.velocity, msg.effort = [0.0, 0.0], [0.0, 0.0], [-float(k), float(k)]
    return msg


def state(k):
    msg = stamped(DiagnosticArray(), k)
    values = {'mode': 'track' if k < 2 else 'turn', 'controller': 'position_controller',
              'V.track': repr(0.5 * k), 'V.turn': repr(2.0 * k)}
    msg.status = [DiagnosticStatus(name='supervisor', hardware_id='wmr', message=values['mode'],
                                   values=[KeyValue(key=a, value=b) for a, b in values.items()])]
    return msg


def path():
    msg = Path()
    for x, y, t in ((0.0, 0.0, 0), (3.0, 4.0, 2)):
        pose = PoseStamped()
        pose.pose.position.x, pose.pose.position.y = x, y
        pose.header.stamp.sec = t
        msg.poses.append(pose)
    return msg


def write(bag_dir, messages):
    lookup = installed_lookup()
    writer = BagWriter(str(bag_dir))
    for i, (topic, msg) in enumerate(messages):
        if not writer.has_topic(topic):
            kind = TYPES[topic[topic.index('/', 1):] if topic.startswith('/robot') else topic]
            writer.add_topic(topic, kind, message_definition(kind, lookup))
        data = msg if isinstance(msg, bytes) else bytes(serialize_message(msg))
        writer.write(topic, data, i, i)
    writer.close()


def steps(n):
    out = [('/reference_path', path())]
    for k in range(n):
        out += [('/odom', odom(k)), ('/wheel_states', wheel_states(k)), ('/reference', reference(k)),
                ('/supervisor/state', state(k))]
    return out


def test_a_bag_of_typed_messages_reads_back_number_for_number(tmp_path):
    write(tmp_path / 'bag', steps(3))
    run = load_run(str(tmp_path / 'bag'), d=0.1, trajectory='t', scheme='1')
    assert list(run.t) == [0.0, 0.001, 0.002]
    assert list(run.x) == [0.0, 0.5, 1.0] and list(run.y) == [0.0, -0.25, -0.5]
    assert run.yaw == pytest.approx([0.0, 0.1, 0.2], abs=1e-12)
    assert list(run.v) == [0.0, 0.01, 0.02] and list(run.omega) == [0.0, -0.02, -0.04]
    assert run.ref.tolist() == [[1.0, 2.0], [2.0, 3.0], [3.0, 4.0]]
    assert list(run.progress) == [0.0, 0.0005, 0.001]
    # the torque applied over step k is the effort of the wheel states of step k + 1, right first
    assert run.tau[:2].tolist() == [[1.0, -1.0], [2.0, -2.0]] and all(math.isnan(v) for v in run.tau[2])
    assert run.mode == ['track', 'track', 'turn']
    assert list(run.lyapunov['turn']) == [0.0, 2.0, 4.0]
    assert run.goal == (3.0, 4.0) and run.length == 5.0 and run.duration == 2.0


def test_the_path_length_is_the_end_events_not_the_sum_of_the_chords(tmp_path):
    """A curve's /reference_path is its chords, a pose every 0.05 m, shorter than the curve; the
    end event carries the exact length, which the average speed divides."""
    end = DiagnosticArray(status=[event_status('end', 'the reference reached the goal', {
        'progress': 2.0, 'duration': 2.0, 'x': 3.0, 'y': 4.0, 'length': 5.25})])
    write(tmp_path / 'bag', steps(3) + [('/reference_events', end)])
    assert load_run(str(tmp_path / 'bag'), d=0.1).length == 5.25  # the chords: 5.0


def test_a_damaged_message_is_refused_naming_its_topic(tmp_path):
    messages = steps(3)
    messages.insert(3, ('/odom', bytes(serialize_message(odom(3)))[:40]))  # cut short
    write(tmp_path / 'bag', messages)
    with pytest.raises(BagReadError, match=r'a /odom message that cannot be read .*truncated'):
        load_run(str(tmp_path / 'bag'), d=0.1)
    result = subprocess.run([sys.executable, '-m', 'wmr_analysis.analyze', str(tmp_path / 'bag')],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert result.stderr.count('\n') == 1 and 'a /odom message that cannot be read' in result.stderr
    assert 'Traceback' not in result.stderr


def test_a_namespace_the_bag_has_no_graph_in_is_named_with_those_it_has(tmp_path):
    """robot1's bag read with --namespace robot2: one line saying the bag has no graph in /robot2
    and naming /robot1 (it said "has no /reference_path: not a run of this graph")."""
    write(tmp_path / 'bag', [(f'/robot1{topic}', msg) for topic, msg in steps(3)])
    run = load_run(str(tmp_path / 'bag'), d=0.1, namespace='robot1')
    assert list(run.x) == [0.0, 0.5, 1.0]
    assert list(load_run(str(tmp_path / 'bag'), d=0.1).x) == [0.0, 0.5, 1.0]  # the one it holds
    result = subprocess.run([sys.executable, '-m', 'wmr_analysis.analyze', str(tmp_path / 'bag'),
                             '--namespace', 'robot2'], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    assert result.stderr.count('\n') == 1 and 'Traceback' not in result.stderr
    assert (f"analyze: error: '{tmp_path / 'bag'}' has no graph in namespace /robot2: it holds the "
            'graph of /robot1 (--namespace /robot1)') == result.stderr.strip()
    with pytest.raises(BagReadError, match=r'has no graph in namespace /: it holds the graph of '
                       r'/robot1'):
        load_run(str(tmp_path / 'bag'), d=0.1, namespace='/')
