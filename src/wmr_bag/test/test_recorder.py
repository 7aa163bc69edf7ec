"""The recorder node with real rclpy and real files, its bags read back by readers written by
others (rosbags, which checks metadata.yaml and the type hashes; mcap-ros2-support, which parses
the ros2msg schema text): in one process, as separate processes stopped by SIGINT/SIGTERM, killed
with SIGKILL and salvaged, and refusing bad parameters.

Every test runs on a DDS domain of its own, outside the range the test sessions draw theirs from.
"""
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import rclpy
import yaml
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Transform, Twist, Vector3
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from wmr_bag import reader as br
from wmr_bag.errors import BagReadError
from wmr_bag.qos import parse_qos_profiles
from wmr_bag.recorder_node import RecorderNode
from wmr_bag.recovery import recover
from wmr_common.node_support import STEP_QOS

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bag_format import LOOKUP, complete_chunk_messages  # noqa: E402  (same test folder)

STEP_NS = 5_000_000
ROS2 = shutil.which('ros2')


@pytest.fixture
def domain():
    """A DDS domain for this test alone (101-232, or this worker's share: WMR_TEST_DOMAINS;
    sessions use 1-100)."""
    low, high = os.environ.get('WMR_TEST_DOMAINS', '101-232').split('-')
    return random.SystemRandom().randint(int(low), int(high))


def stamp(step):
    return Time(sec=step * STEP_NS // 1_000_000_000, nanosec=step * STEP_NS % 1_000_000_000)


# -- the published messages and how to compare them -------------------------------------------

def make_clock(i):
    return Clock(clock=stamp(i))


def make_odom(i):
    msg = Odometry()
    msg.header.stamp, msg.header.frame_id, msg.child_frame_id = stamp(i), 'odom', 'base_link'
    msg.pose.pose.position.x, msg.pose.pose.position.y = 0.01 * i, -0.5 * i
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = 0.1, 0.99
    msg.pose.covariance[0] = float(i)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = 0.25 + i, -0.125 * i
    return msg


def make_joints(i):
    msg = JointState()
    msg.header.stamp = stamp(i)
    msg.name = ['right_wheel_joint', 'left_wheel_joint']
    msg.position, msg.velocity, msg.effort = [float(i), 2.0 * i], [0.5 * i, -0.5 * i], [1e-3 * i, 0.0]
    return msg


def make_state(i):
    msg = DiagnosticArray()
    msg.header.stamp = stamp(i)
    msg.status = [DiagnosticStatus(level=DiagnosticStatus.WARN, name='supervisor', message=f'mode {i % 3}',
                                   hardware_id='wmr', values=[KeyValue(key='step', value=str(i)),
                                                              KeyValue(key='V_1', value=f'{0.1 * i:.3f}')])]
    return msg


def make_reference(i):
    msg = MultiDOFJointTrajectory()
    msg.header.stamp, msg.header.frame_id = stamp(i), 'odom'
    msg.joint_names = ['base_link']
    msg.points = [MultiDOFJointTrajectoryPoint(
        transforms=[Transform(translation=Vector3(x=0.02 * i, y=1.0, z=0.0))],
        velocities=[Twist(linear=Vector3(x=0.3), angular=Vector3(z=0.01 * i))],
        accelerations=[], time_from_start=Duration(sec=i // 100, nanosec=(i % 100) * 10_000_000))]
    return msg


TOPICS = {  # topic: (type, message class, maker)
    '/clock': ('rosgraph_msgs/msg/Clock', Clock, make_clock),
    '/odom': ('nav_msgs/msg/Odometry', Odometry, make_odom),
    '/wheel_states': ('sensor_msgs/msg/JointState', JointState, make_joints),
    '/supervisor/state': ('diagnostic_msgs/msg/DiagnosticArray', DiagnosticArray, make_state),
    '/reference': ('trajectory_msgs/msg/MultiDOFJointTrajectory', MultiDOFJointTrajectory, make_reference),
}


def floats(values):
    return tuple(float(v) for v in values)


def t_of(t):
    return (int(t.sec), int(t.nanosec))


def level(value):
    return value[0] if isinstance(value, (bytes, bytearray)) else int(value)


def signature(topic, m):
    """The published contents of a message, read through attribute access only, so that an
    rclpy message, a rosbags dataclass and an mcap-ros2 dynamic message compare equal."""
    if topic == '/clock':
        return t_of(m.clock)
    head = (t_of(m.header.stamp), m.header.frame_id)
    if topic == '/odom':
        p, t = m.pose, m.twist
        return head + (m.child_frame_id, p.pose.position.x, p.pose.position.y, p.pose.orientation.z,
                       p.pose.orientation.w, floats(p.covariance), t.twist.linear.x, t.twist.angular.z)
    if topic == '/wheel_states':
        return head + (tuple(m.name), floats(m.position), floats(m.velocity), floats(m.effort))
    if topic == '/supervisor/state':
        return head + tuple((level(s.level), s.name, s.message, s.hardware_id,
                             tuple((v.key, v.value) for v in s.values)) for s in m.status)
    if topic == '/reference':
        return head + (tuple(m.joint_names),) + tuple(
            (tuple((x.translation.x, x.translation.y, x.rotation.w) for x in p.transforms),
             tuple((v.linear.x, v.angular.z) for v in p.velocities), len(p.accelerations),
             t_of(p.time_from_start)) for p in m.points)
    raise KeyError(topic)


def dependency_tree(msg_class):
    """pkg/Type names reachable from a message class's fields (rclpy's own field lists)."""
    found = set()

    def walk(cls):
        for field_type in cls.get_fields_and_field_types().values():
            base = re.sub(r'\[\d+\]$', '', re.sub(r'^sequence<(.*?)(, \d+)?>$', r'\1', field_type))
            if '/' in base and base not in found:
                found.add(base)
                package, name = base.split('/')
                walk(br.message_class(f'{package}/msg/{name}'))

    walk(msg_class)
    return found


# -- in one process ------------------------------------------------------------------------------

def spin_until(executor, condition, timeout=20.0, what='condition'):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        executor.spin_once(timeout_sec=0.02)


class Tap(Node):
    """Raw subscriptions beside the recorder's: the bytes as the middleware delivers them."""

    def __init__(self, topics, **kwargs):
        super().__init__('tap', **kwargs)
        self.received = {topic: [] for topic in topics}
        for topic, (_, cls, _) in topics.items():
            self.create_subscription(cls, topic, self.received[topic].append, STEP_QOS, raw=True)


def read_summary(mcap_file):
    from mcap.reader import make_reader
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream)
        return reader.get_header(), reader.get_summary()


def test_in_process_recording_is_complete_and_reads_with_others(tmp_path, domain):
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader

    n = 150
    bag = tmp_path / 'run'
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        recorder = RecorderNode(context=context, parameter_overrides=[
            Parameter('output', value=str(bag)), Parameter('use_sim_time', value=True),
            Parameter('chunk_size', value=16384)])
        source = Node('source', context=context)
        pubs = {topic: source.create_publisher(cls, topic, STEP_QOS) for topic, (_, cls, _) in TOPICS.items()}
        tap = Tap(TOPICS, context=context)
        executor = SingleThreadedExecutor(context=context)
        for node in (recorder, source, tap):
            executor.add_node(node)
        published = {topic: [] for topic in TOPICS}

        def publish_step(i):
            for topic, (_, _, make) in TOPICS.items():  # /clock first, as the plant does
                published[topic].append(make(i))
                pubs[topic].publish(published[topic][-1])

        # The recorder's time source and the tap are matched before /clock starts.
        spin_until(executor, lambda: pubs['/clock'].get_subscription_count() >= 2, what='matching')
        wall_start = time.time_ns()
        publish_step(1)
        spin_until(executor, lambda: set(TOPICS) <= set(recorder.subscribed_topics),
                   what='the recorder to subscribe')
        type_hashes = {t: str(source.get_publishers_info_by_topic(t)[0].topic_type_hash) for t in TOPICS}
        for i in range(2, n // 2):  # the graph's pace: each step delivered before the next
            publish_step(i)
            spin_until(executor, lambda: all(len(r) == i for r in tap.received.values()), what=f'step {i}')
        for i in range(n // 2, n + 1):  # a burst nobody spins for: the drain at shutdown writes it
            publish_step(i)
        assert recorder.finish() == 0
        spin_until(executor, lambda: all(len(r) == n for r in tap.received.values()), what='the tap')
        wall_end = time.time_ns()
        counts = recorder.counts
        for node in (recorder, source, tap):
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)

    expected = {topic: n for topic in TOPICS}
    assert {t: counts[t] for t in TOPICS} == expected
    # Like `ros2 bag record -a`: /rosout and /parameter_events are recorded too.
    assert {'/rosout', '/parameter_events'} <= set(counts)

    # metadata.yaml, through rosbags (which validates it) and as YAML
    with Reader(bag) as reader:
        assert {c.topic: c.msgcount for c in reader.connections if c.topic in TOPICS} == expected
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert (info['version'], info['storage_identifier'], info['relative_file_paths']) == (9, 'mcap', ['run_0.mcap'])
    assert (info['compression_format'], info['compression_mode'], info['ros_distro']) == ('', '', 'jazzy')
    assert info['message_count'] == sum(counts.values()) == info['files'][0]['message_count']
    meta_topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    for topic, (type_name, _, _) in TOPICS.items():
        entry = meta_topics[topic]
        assert entry['message_count'] == n
        assert entry['topic_metadata']['type'] == type_name
        assert entry['topic_metadata']['type_description_hash'] == type_hashes[topic]
        (offer,) = entry['topic_metadata']['offered_qos_profiles']
        assert (offer['reliability'], offer['durability']) == ('reliable', 'transient_local')

    # the MCAP itself: profile, schemas, channels, statistics
    header, summary = read_summary(bag / 'run_0.mcap')
    assert header.profile == 'ros2' and header.library
    assert {summary.channels[c].topic: k for c, k in summary.statistics.channel_message_counts.items()
            if summary.channels[c].topic in TOPICS} == expected
    assert len(summary.chunk_indexes) > 1 and all(i.compression == 'zstd' for i in summary.chunk_indexes)
    channels = {c.topic: c for c in summary.channels.values()}
    for topic, (type_name, cls, _) in TOPICS.items():
        channel = channels[topic]
        schema = summary.schemas[channel.schema_id]
        assert (schema.name, schema.encoding, channel.message_encoding) == (type_name, 'ros2msg', 'cdr')
        text = schema.data.decode()
        package, _, name = type_name.split('/')
        sep = '=' * 80
        assert text.startswith(LOOKUP(package, 'msg', name, '.msg'))
        lines = text.split('\n')
        deps = [lines[k + 1] for k, line in enumerate(lines) if line == sep]
        assert all(re.fullmatch(r'MSG: [a-z_]+/[A-Za-z0-9]+', d) for d in deps)
        assert text.count(sep) == text.count('\n' + sep + '\nMSG: ')
        assert {d[5:] for d in deps} == dependency_tree(cls) and len(deps) == len(set(deps))
        assert re.fullmatch(r'RIHS01_[0-9a-f]{64}', channel.metadata['topic_type_hash'])
        assert channel.metadata['topic_type_hash'] == type_hashes[topic]
        (offer,) = parse_qos_profiles(channel.metadata['offered_qos_profiles'])
        assert (offer.reliability, offer.durability) == ('reliable', 'transient_local')

    # every message: bytes as received, contents as published, through three readers
    raw = {topic: [] for topic in TOPICS}
    times = []
    for message in br.iter_raw(str(bag), log_time_order=False):
        if message.topic in TOPICS:
            raw[message.topic].append(message.data)
            times.append(message.log_time_ns)
    for topic, (_, cls, _) in TOPICS.items():
        assert raw[topic] == [bytes(b) for b in tap.received[topic]]
        assert [deserialize_message(b, cls) for b in raw[topic]] == published[topic]
    # log time: the recorder's simulation clock, which only moves forward within the run
    assert times == sorted(times)
    assert STEP_NS <= times[0] and times[-1] <= n * STEP_NS

    with AnyReader([bag]) as reader:
        decoded = {topic: [] for topic in TOPICS}
        for connection, _, data in reader.messages([c for c in reader.connections if c.topic in TOPICS]):
            decoded[connection.topic].append(reader.deserialize(data, connection.msgtype))
    dynamic = {topic: [] for topic in TOPICS}
    publish_times = []
    for message in read_ros2_messages(str(bag / 'run_0.mcap'), topics=list(TOPICS)):
        dynamic[message.channel.topic].append(message.ros_msg)
        publish_times.append(message.publish_time_ns)
    for topic in TOPICS:
        want = [signature(topic, m) for m in published[topic]]
        assert [signature(topic, m) for m in decoded[topic]] == want
        assert [signature(topic, m) for m in dynamic[topic]] == want
    # publish time: the publisher's source timestamp (wall clock), as rosbag2 Jazzy records it
    assert all(wall_start <= t <= wall_end for t in publish_times)


def test_a_topic_list_records_only_those_topics(tmp_path, domain):
    bag = tmp_path / 'some'
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        recorder = RecorderNode(context=context, parameter_overrides=[
            Parameter('output', value=str(bag)), Parameter('topics', value=['/odom', 'wheel_states']),
            Parameter('compression', value='lz4'), Parameter('use_sim_time', value=False)])
        wall_start = time.time_ns()
        source = Node('source', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(recorder)
        executor.add_node(source)
        odom = source.create_publisher(Odometry, '/odom', STEP_QOS)
        other = source.create_publisher(Clock, '/not_recorded', STEP_QOS)
        for i in range(1, 21):
            odom.publish(make_odom(i))
            other.publish(make_clock(i))
        spin_until(executor, lambda: recorder.counts.get('/odom') == 20, what='/odom')
        # /wheel_states has no publisher yet: subscribed as soon as its type is known
        joints = source.create_publisher(JointState, '/wheel_states', STEP_QOS)
        joints.publish(make_joints(1))
        spin_until(executor, lambda: recorder.counts.get('/wheel_states') == 1, what='/wheel_states')
        recorder.finish()
        wall_end = time.time_ns()
        for node in (recorder, source):
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert br.message_counts(str(bag)) == {'/odom': 20, '/wheel_states': 1}
    # without simulation time, log times are wall-clock times
    assert all(wall_start <= m.log_time_ns <= wall_end for m in br.iter_raw(str(bag)))
    header, summary = read_summary(bag / 'some_0.mcap')
    assert {i.compression for i in summary.chunk_indexes} == {'lz4'}


def test_a_topic_list_without_the_clock_still_logs_simulation_time(tmp_path, domain):
    """With use_sim_time and /clock not among the topics, the clock is read but not recorded:
    recording starts with the clock and each message's log time is the newest clock stamp."""
    bag = tmp_path / 'noclock'
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        recorder = RecorderNode(context=context, parameter_overrides=[
            Parameter('output', value=str(bag)), Parameter('topics', value=['/odom'])])
        source = Node('source', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(recorder)
        executor.add_node(source)
        clock = source.create_publisher(Clock, '/clock', STEP_QOS)
        odom = source.create_publisher(Odometry, '/odom', STEP_QOS)
        spin_until(executor, lambda: clock.get_subscription_count() >= 1, what='the clock matched')
        clock.publish(make_clock(1))
        spin_until(executor, lambda: odom.get_subscription_count() >= 1, what='/odom subscribed')
        for i in range(2, 12):
            clock.publish(make_clock(i))
            spin_until(executor, lambda: recorder._now() == i * STEP_NS,
                       what=f'clock {i}')
            odom.publish(make_odom(i))
            spin_until(executor, lambda: recorder.counts.get('/odom') == i - 1, what=f'odom {i}')
        recorder.finish()
        for node in (recorder, source):
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert br.message_counts(str(bag)) == {'/odom': 10}
    assert [m.log_time_ns for m in br.iter_raw(str(bag))] == [
        i * STEP_NS for i in range(2, 12)]


def test_a_publisher_that_joins_with_a_qos_the_recording_cannot_take_is_warned_once(tmp_path, domain):
    """The recorder subscribes /odom reliable and transient local (what the graph offers); a second
    publisher that joins later best effort is one it cannot receive from: one warning, naming the
    topic, however many steps follow; the first publisher's messages go on being recorded."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    warnings = []
    try:
        recorder = RecorderNode(context=context, parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'bag')), Parameter('topics', value=['/odom']),
            Parameter('use_sim_time', value=False)])
        recorder.get_logger().warn = lambda text, **_: warnings.append(text)
        source = Node('source', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(recorder)
        executor.add_node(source)
        odom = source.create_publisher(Odometry, '/odom', STEP_QOS)
        odom.publish(make_odom(1))
        spin_until(executor, lambda: recorder.counts.get('/odom') == 1, what='/odom')
        source.create_publisher(Odometry, '/odom', QoSProfile(
            depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        spin_until(executor, lambda: warnings, what='the warning')
        for i in range(2, 12):
            odom.publish(make_odom(i))
        spin_until(executor, lambda: recorder.counts.get('/odom') == 11, what='/odom')
        recorder.finish()
        for node in (recorder, source):
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert len(warnings) == 1 and "new publisher on '/odom'" in warnings[0], warnings


# -- separate processes -----------------------------------------------------------------------

SOURCE = textwrap.dedent('''
    """Publishes /clock alone until the recorder subscribes to /wheel_states, then N steps of
    /clock + /wheel_states (position [i, 2i]); prints SUBSCRIBED, HALF, DONE <clocks> <joints>;
    then stays until stopped."""
    import sys, time
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from wmr_common.node_support import STEP_QOS

    def main():
        n = int(sys.argv[1])
        rclpy.init()
        node = Node('source')
        clock = node.create_publisher(Clock, '/clock', STEP_QOS)
        joints = node.create_publisher(JointState, '/wheel_states', STEP_QOS)
        clocks = 0
        def tick():
            nonlocal clocks
            clocks += 1
            t = clocks * 5_000_000
            clock.publish(Clock(clock=Time(sec=t // 10**9, nanosec=t % 10**9)))
        try:
            while joints.get_subscription_count() == 0:
                tick()
                rclpy.spin_once(node, timeout_sec=0.01)
            print('SUBSCRIBED', flush=True)
            for i in range(1, n + 1):
                tick()
                msg = JointState(name=['r', 'l'], position=[float(i), 2.0 * i])
                joints.publish(msg)
                time.sleep(0.002)
                if i == n // 2:
                    print('HALF', flush=True)
            print('DONE', clocks, n, flush=True)
            rclpy.spin(node)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            node.destroy_node()
            rclpy.try_shutdown()

    main()
''')


class Processes:
    """The recorder (``ros2 run``) and the source as processes of their own on one domain."""

    def __init__(self, tmp_path, domain):
        assert ROS2, 'no ros2 on PATH: source scripts/env.sh'
        self.tmp_path = tmp_path
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                        PYTHONUNBUFFERED='1')
        self.started = []

    def recorder(self, *params):
        args = [ROS2, 'run', 'wmr_bag', 'recorder', '--ros-args']
        for p in params:
            args += ['-p', p]
        return self._start('recorder', args)

    def source(self, n):
        script = self.tmp_path / 'source.py'
        script.write_text(SOURCE)
        return self._start('source', [sys.executable, str(script), str(n)])

    def _start(self, name, args):
        log_path = self.tmp_path / f'{name}{len(self.started)}.log'
        with open(log_path, 'w') as log:
            process = subprocess.Popen(args, env=self.env, stdout=subprocess.PIPE if name == 'source' else log,
                                       stderr=subprocess.STDOUT, text=True, start_new_session=True)
        process.log_path = log_path
        self.started.append(process)
        return process

    @staticmethod
    def wait_line(process, word, timeout=60.0):
        import selectors
        selector = selectors.DefaultSelector()
        selector.register(process.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if selector.select(timeout=0.5):
                line = process.stdout.readline()
                if not line:
                    break
                if line.startswith(word):
                    return line.split()
        raise AssertionError(f'{word} not printed by the source within {timeout} s')

    @staticmethod
    def signal(process, sig):
        os.killpg(process.pid, sig)

    def stop_all(self):
        for process in self.started:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait(timeout=10)


@pytest.fixture
def processes(tmp_path, domain):
    group = Processes(tmp_path, domain)
    yield group
    group.stop_all()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_finalizes_the_bag_and_exits_0(tmp_path, processes, sig):
    from rosbags.highlevel import AnyReader
    bag = tmp_path / 'bag'
    recorder = processes.recorder(f'output:={bag}', 'chunk_size:=8192')  # simulation time by default
    source = processes.source(300)
    processes.wait_line(source, 'SUBSCRIBED')
    _, clocks, joints = processes.wait_line(source, 'DONE')
    time.sleep(1.0)  # let the last steps cross the process boundary
    processes.signal(recorder, sig)
    start = time.monotonic()
    status = recorder.wait(timeout=10)
    assert time.monotonic() - start < 5.0
    log = recorder.log_path.read_text()
    assert status == 0, log
    assert 'Traceback' not in log
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        positions = [list(reader.deserialize(d, c.msgtype).position)
                     for c, _, d in reader.messages([c for c in reader.connections if c.topic == '/wheel_states'])]
    assert counts['/wheel_states'] == int(joints) and counts['/clock'] == int(clocks)
    assert positions == [[float(i), 2.0 * i] for i in range(1, int(joints) + 1)]
    assert f'/wheel_states: {joints} messages' in log and 'log times in simulation time' in log
    log_times = [m.log_time_ns for m in br.iter_raw(str(bag), ['/wheel_states'])]
    assert 0 < log_times[0] and log_times[-1] <= int(clocks) * STEP_NS  # the source's /clock


def test_sigkill_leaves_complete_chunks_that_recover_salvages(tmp_path, processes):
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader
    bag = tmp_path / 'killed'
    recorder = processes.recorder(f'output:={bag}', 'use_sim_time:=true', 'chunk_size:=2048')
    source = processes.source(1500)
    processes.wait_line(source, 'SUBSCRIBED')
    processes.wait_line(source, 'HALF')
    processes.signal(recorder, signal.SIGKILL)
    assert recorder.wait(timeout=10) == -signal.SIGKILL
    assert os.listdir(bag) == ['killed_0.mcap']  # no metadata.yaml: it is written on close
    data = (bag / 'killed_0.mcap').read_bytes()
    with pytest.raises(BagReadError, match='wmr_bag.recovery'):
        list(br.iter_raw(str(bag)))

    report = recover(str(bag / 'killed_0.mcap'), str(tmp_path / 'saved'))
    assert not report.complete and report.chunks > 0
    assert report.message_count == complete_chunk_messages(data) > 0
    with AnyReader([tmp_path / 'saved']) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        positions = [reader.deserialize(d, c.msgtype).position[0]
                     for c, _, d in reader.messages([c for c in reader.connections if c.topic == '/wheel_states'])]
    # a prefix: the first messages in order, none missing
    assert positions == [float(i) for i in range(1, len(positions) + 1)] and positions
    assert counts == report.counts
    assert len(list(read_ros2_messages(str(tmp_path / 'saved' / 'saved_0.mcap')))) == report.message_count


BAD = [
    (["output:=''"], 'output'),
    (['output:={full}'], 'output'),
    (['output:={new}', 'compression:=brotli'], 'compression'),
    (['output:={new}', 'chunk_size:=0'], 'chunk_size'),
    (['output:={new}', 'chunk_size:=lots'], 'chunk_size'),
    (['output:={new}', 'bogus:=1'], 'bogus'),
    (['output:={new}', "topics:=['not a name']"], 'topics'),
]


def test_bad_parameters_are_refused_with_one_line(tmp_path, processes):
    full = tmp_path / 'full'
    full.mkdir()
    (full / 'keep.txt').write_text('x')
    runs = []
    for k, (params, name) in enumerate(BAD):
        new = tmp_path / f'new{k}'
        process = processes.recorder(*[p.format(full=full, new=new) for p in params])
        runs.append((process, name, new))
    for process, name, new in runs:
        status = process.wait(timeout=60)
        log = process.log_path.read_text()
        assert status != 0, log
        lines = [line for line in log.splitlines() if line.strip()]
        assert len(lines) == 1 and f"parameter '{name}'" in lines[0], log
        assert not new.exists()
    assert os.listdir(full) == ['keep.txt']
