"""The live view as a process (scripts/run_live_view.sh): a Foxglove WebSocket client subscribes
per the protocol and receives the /odom messages a peer publishes as the CDR bytes rclpy
published (decoded here to the published message and numbers), the robot's pose as a foxglove.FrameTransform
odom -> base_link, the latched /reference_path although it connected after it was published, and
the server's time on the simulation clock. SIGINT stops the node with status 0. And
``run_scenario.sh --live-view`` runs it with a short graph: the /odom a client receives are the bag's,
the bag holds the plant's /robot_description, and the live view stops with the graph, status 0.

Both names of the protocol: a client offering only ``foxglove.sdk.v1`` and one offering only
``foxglove.websocket.v1`` each get the name they offered and the /odom published; a client
offering neither is answered 400 and the live view logs the refusal with its reason. Foxglove's
own client library (``@foxglove/ws-protocol`` 0.8.0, offering only ``foxglove.websocket.v1``,
with Foxglove's ROS 2 CDR reader; test/foxglove_js, installed by scripts/setup.sh) decodes the
/odom published."""
from __future__ import annotations

import base64
import json
import math
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from foxglove_client import FoxgloveClient, protobuf_fields
from scenario_process import (Peer, ScenarioRun, domain_id, odom_sequence, start_node,
                              stop_node)

NS = 1_000_000_000
SERVING = re.compile(r'serving .* on ws://127\.0\.0\.1:(\d+) ')


def wait_for_port(log: Path, process, timeout: float = 60.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = SERVING.search(log.read_text())
        if m:
            return int(m.group(1))
        assert process.poll() is None, log.read_text()
        time.sleep(0.1)
    raise AssertionError(f'the live view did not start within {timeout} s:\n{log.read_text()}')


def poses(k: int) -> tuple[float, float, float, float, float]:
    """(x, y, yaw, v, omega) of the k-th published /odom: hand-chosen, all different."""
    return 0.1 * k, -0.05 * k, 0.3 + 0.2 * k, 0.5 + 0.01 * k, -0.4 + 0.05 * k


@pytest.mark.timeout(180)
def test_a_foxglove_client_receives_odom_bytes_pose_and_latched_path(tmp_path):
    from nav_msgs.msg import Odometry, Path as PathMsg
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import deserialize_message
    from typed_encoders import encode_odom
    from wmr_common.codec import decode_odom
    from wmr_common.conventions import yaw_to_quaternion
    from wmr_common.node_support import LATCHED_QOS, STEP_QOS

    domain = domain_id()
    log = tmp_path / 'live_view.log'
    # the default sampling (the newest message of each topic, max_rate times a second)
    process = start_node('run_live_view.sh', '--ros-args', '-p', 'live_view:port:=0',
                         domain=domain, log=log)
    try:
        port = wait_for_port(log, process)
        with Peer(domain) as peer:
            odom_pub = peer.node.create_publisher(Odometry, '/odom', STEP_QOS)
            path_pub = peer.node.create_publisher(PathMsg, '/reference_path', LATCHED_QOS)
            path = PathMsg()
            path.header.frame_id = 'odom'
            for x, y in ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)):
                pose = PoseStamped()
                pose.header.frame_id = 'odom'
                pose.pose.position.x, pose.pose.position.y = x, y
                path.poses.append(pose)
            path_pub.publish(path)  # before any client connects: latched
            first = encode_odom(0, (0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0))
            odom_pub.publish(first)  # makes /odom known to the live view
            with FoxgloveClient(f'ws://127.0.0.1:{port}') as client:
                deadline = time.monotonic() + 30
                while time.monotonic() < deadline and not {'/odom', '/reference_path', '/tf'} <= set(client.channels):
                    peer.spin_for(0.1)
                    client._receive(0.1)
                channels = client.wait_for_channels({'/odom', '/reference_path', '/tf'}, 5)
                assert channels['/odom']['encoding'] == 'cdr'
                assert channels['/odom']['schemaName'] == 'nav_msgs/msg/Odometry'
                assert channels['/odom']['schemaEncoding'] == 'ros2msg'
                assert 'geometry_msgs/PoseWithCovariance pose' in channels['/odom']['schema']
                assert channels['/tf']['schemaName'] == 'foxglove.FrameTransform'
                assert client.ws.subprotocol == 'foxglove.sdk.v1'
                assert client.server_info is not None
                client.subscribe(['/odom', '/reference_path', '/tf'])
                time.sleep(0.3)  # the subscription reaches the server
                published = {}
                for k in range(1, 11):
                    x, y, yaw, v, omega = poses(k)
                    stamp = k * 1_000_000  # 1 ms steps
                    msg = encode_odom(stamp, (x, y, *yaw_to_quaternion(yaw), v, omega))
                    odom_pub.publish(msg)
                    published[stamp] = (msg, (x, y, yaw, v, omega))
                    peer.spin_for(0.15)  # three sampling periods (max_rate 20 Hz): each is taken

                def complete(messages):
                    odoms = {t for topic, t, _ in messages if topic == '/odom'}
                    tfs = {t for topic, t, _ in messages if topic == '/tf'}
                    return (set(published) <= odoms and set(published) <= tfs
                            and any(m[0] == '/reference_path' for m in messages))
                messages = client.collect(complete, timeout=20)
                client.collect(lambda _: max(published) in client.times, timeout=3)
    finally:
        status = stop_node(process)
    text = log.read_text()

    odoms = {t: payload for topic, t, payload in messages if topic == '/odom'}
    missing = set(published) - set(odoms)
    assert not missing, f'/odom at {sorted(missing)} not received\n{text}'
    for stamp, (msg, (x, y, yaw, v, omega)) in published.items():
        # CDR as published (the padding bytes between fields are not defined: compared decoded)
        assert deserialize_message(odoms[stamp], Odometry) == msg
        m = decode_odom(odoms[stamp])
        assert (m.x, m.y, m.v, m.omega) == (x, y, v, omega)
        assert math.isclose(math.remainder(m.yaw - yaw, 2 * math.pi), 0.0, abs_tol=1e-12)

    # the pose as a foxglove.FrameTransform (protobuf), odom -> base_link, at the odom stamps
    transforms = {t: protobuf_fields(payload) for topic, t, payload in messages if topic == '/tf'}
    assert set(published) <= set(transforms)
    for stamp, (_, (x, y, yaw, _, _)) in published.items():
        fields = transforms[stamp]
        assert fields[2] == [b'odom'] and fields[3] == [b'base_link']
        translation = protobuf_fields(fields[4][0])
        rotation = protobuf_fields(fields[5][0])
        assert (translation.get(1, [0.0])[0], translation.get(2, [0.0])[0]) == (x, y)
        qz, qw = rotation.get(3, [0.0])[0], rotation.get(4, [0.0])[0]
        assert math.isclose(qz, math.sin(yaw / 2), abs_tol=1e-12)
        assert math.isclose(qw, math.cos(yaw / 2), abs_tol=1e-12)
        stamp_fields = protobuf_fields(fields[1][0])
        assert stamp_fields.get(1, [0])[0] * NS + stamp_fields.get(2, [0])[0] == stamp

    # the latched path reached a client that connected after it was published
    path_payloads = [payload for topic, _, payload in messages if topic == '/reference_path']
    assert deserialize_message(path_payloads[0], PathMsg) == path
    # the server's time is the simulation time: the newest stamp seen
    assert max(client.times) == max(published)
    assert status == 0, text


@pytest.mark.timeout(600)
def test_run_scenario_live_view_serves_the_odom_the_bag_records(tmp_path):
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message
    from wmr_common.codec import decode_odom

    params = {'live_view': {'port': 0}}
    with ScenarioRun(tmp_path / 'run', domain_id(), params=params, args=('--live-view',),
                     layout='composed') as run:  # the live view is a process of its own in both
        run.wait_until(lambda: SERVING.search(run.log('live_view')), 120, 'the live view serving')
        port = int(SERVING.search(run.log('live_view')).group(1))
        with FoxgloveClient(f'ws://127.0.0.1:{port}') as client:
            client.wait_for_channels({'/odom'}, 240)  # once the plant publishes
            client.subscribe(['/odom'])
            messages = client.collect(lambda _: False, timeout=500)  # until the server stops
        status = run.wait(timeout=120)
        assert status == 0, run.report()
    statuses = run.statuses()
    assert statuses.get('live_view') == '0', statuses
    assert 'live view: connect Foxglove to ws://127.0.0.1:' in run.stdout
    recorded = {row[0]: row[1:] for row in odom_sequence(run.bag)}
    received = {t: payload for topic, t, payload in messages if topic == '/odom'}
    assert received, run.log('live_view')
    for stamp, payload in received.items():
        msg = deserialize_message(payload, Odometry)
        p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
        assert recorded[stamp] == (p.x, p.y, q.z, q.w, tw.linear.x, tw.angular.z)
        assert decode_odom(payload).x == p.x
    # sampled 20 times a second of wall time over a run of several seconds
    assert len(received) >= 10, sorted(received)
    assert 'stopped: ' in run.log('live_view')
    # the plant's latched URDF, recorded once: the bag shows the robot in Foxglove as the live view
    import xml.etree.ElementTree as ET
    from wmr_bag import reader as bag_reader
    import yaml
    (description,) = [m.message.data for m in bag_reader.iter_messages(str(run.bag),
                                                                       ['/robot_description'])]
    robot = yaml.safe_load((Path(__file__).resolve().parents[1] / 'config' / 'robot.yaml')
                           .read_text())['/**']['ros__parameters']['robot']
    joint = ET.fromstring(description).find("joint[@name='right_wheel_joint']/origin")
    assert [float(v) for v in joint.get('xyz').split()] == [0.0, -robot['b'], robot['r']]


JS_CLIENT = Path(__file__).resolve().parent / 'foxglove_js'


@pytest.fixture(scope='module')
def live_view(tmp_path_factory):
    """One live view process for the tests below: (port, log, domain)."""
    domain = domain_id()
    log = tmp_path_factory.mktemp('live_view') / 'live_view.log'
    process = start_node('run_live_view.sh', '--ros-args', '-p', 'live_view:port:=0',
                         domain=domain, log=log)
    try:
        yield wait_for_port(log, process), log, domain
    finally:
        status = stop_node(process)
    assert status == 0, log.read_text()


class OdomSource:
    """A peer publishing /odom with poses(k) at stamps of k ms, one every ``period`` of wall time
    while ``spin()`` is called; ``published``: stamp -> (x, y, yaw, v, omega)."""

    def __init__(self, peer, period: float = 0.15):
        from nav_msgs.msg import Odometry
        from wmr_common.node_support import STEP_QOS
        self.peer, self.period, self.k = peer, period, 0
        self.published: dict[int, tuple] = {}
        self.pub = peer.node.create_publisher(Odometry, '/odom', STEP_QOS)
        self.next = 0.0

    def spin(self, seconds: float) -> None:
        from typed_encoders import encode_odom
        from wmr_common.conventions import yaw_to_quaternion
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if time.monotonic() >= self.next:
                self.k += 1
                x, y, yaw, v, omega = poses(self.k)
                self.pub.publish(encode_odom(self.k * 1_000_000,
                                             (x, y, *yaw_to_quaternion(yaw), v, omega)))
                self.published[self.k * 1_000_000] = (x, y, yaw, v, omega)
                self.next = time.monotonic() + self.period
            self.peer.spin_for(0.02)


def check_odom(payload: bytes, expected) -> None:
    from wmr_common.codec import decode_odom
    m = decode_odom(payload)
    x, y, yaw, v, omega = expected
    assert (m.x, m.y, m.v, m.omega) == (x, y, v, omega)
    assert math.isclose(math.remainder(m.yaw - yaw, 2 * math.pi), 0.0, abs_tol=1e-12)


@pytest.mark.timeout(180)
@pytest.mark.parametrize('subprotocol', ['foxglove.sdk.v1', 'foxglove.websocket.v1'])
def test_a_client_offering_one_name_alone_gets_it_and_the_odom(live_view, subprotocol):
    port, log, domain = live_view
    with Peer(domain) as peer:
        source = OdomSource(peer)
        source.spin(1.0)  # /odom known to the live view
        with FoxgloveClient(f'ws://127.0.0.1:{port}', subprotocols=[subprotocol]) as client:
            assert client.ws.subprotocol == subprotocol
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and '/odom' not in client.channels:
                source.spin(0.1)
                client._receive(0.1)
            client.wait_for_channels({'/odom'}, 5)
            client.subscribe(['/odom'])
            messages = []
            while time.monotonic() < deadline and len(messages) < 3:
                source.spin(0.2)
                messages = client.collect(lambda m: len(m) >= 3, timeout=0.2)
    assert len(messages) >= 3, log.read_text()
    for topic, stamp, payload in messages:
        assert topic == '/odom'
        check_odom(payload, source.published[stamp])
    assert re.search(rf'client 127\.0\.0\.1:\d+ connected: subprotocol {re.escape(subprotocol)}',
                     log.read_text())


@pytest.mark.timeout(60)
def test_a_client_offering_neither_name_is_refused_and_the_reason_logged(live_view):
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect
    port, log, _ = live_view
    with pytest.raises(InvalidStatus) as info:
        connect(f'ws://127.0.0.1:{port}', subprotocols=['foxglove.websocket.v2'], open_timeout=10)
    assert info.value.response.status_code == 400
    assert b'the client offers foxglove.websocket.v2' in info.value.response.body
    deadline = time.monotonic() + 10
    pattern = re.compile(r'WARN.*refused a WebSocket handshake from 127\.0\.0\.1:\d+: the client '
                         r'offers foxglove\.websocket\.v2; accepted: foxglove\.sdk\.v1, '
                         r'foxglove\.sdk\.v1\.1, foxglove\.websocket\.v1')
    while not pattern.search(log.read_text()) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert pattern.search(log.read_text()), log.read_text()


def js_client_ready() -> None:
    """Foxglove's client installed (scripts/setup.sh: npm ci in test/foxglove_js), else fail:
    this test is never skipped."""
    if shutil.which('node') is None:
        pytest.fail('Node.js is not on PATH: the test with Foxglove\'s own client needs Node.js >= 18')
    lock = (JS_CLIENT / 'package-lock.json').read_text()
    installed = JS_CLIENT / 'node_modules' / '@foxglove' / 'ws-protocol' / 'package.json'
    if not installed.exists() or json.loads(installed.read_text())['version'] not in lock:
        pytest.fail(f'{JS_CLIENT}/node_modules is not installed: run scripts/setup.sh (npm ci)')


@pytest.mark.timeout(180)
def test_foxglove_s_own_client_library_decodes_the_odom_published(live_view):
    js_client_ready()
    port, log, domain = live_view
    with Peer(domain) as peer:
        source = OdomSource(peer)
        source.spin(1.0)
        client = subprocess.Popen(
            ['node', str(JS_CLIENT / 'client.mjs'), f'ws://127.0.0.1:{port}', '--topics',
             '/odom,/tf', '--count', '4', '--timeout', '60'],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=JS_CLIENT)
        try:
            while client.poll() is None:
                source.spin(0.1)
        finally:
            if client.poll() is None:
                client.kill()
        out, err = client.communicate(timeout=10)
    events = [json.loads(line) for line in out.splitlines()]
    assert client.returncode == 0, (out, err, log.read_text())
    assert events[0] == {'event': 'open', 'subprotocol': 'foxglove.websocket.v1'}
    advertised = {e['topic']: e for e in events if e['event'] == 'advertise'}
    assert advertised['/odom']['schemaName'] == 'nav_msgs/msg/Odometry'
    assert advertised['/odom']['encoding'] == 'cdr'
    assert advertised['/tf']['schemaName'] == 'foxglove.FrameTransform'
    odoms = [e for e in events if e['event'] == 'message' and e['topic'] == '/odom']
    assert len(odoms) >= 4
    for e in odoms:
        stamp = int(e['logTime'])
        x, y, yaw, v, omega = source.published[stamp]
        m = e['message']   # decoded by @foxglove/rosmsg2-serialization from the ros2msg schema
        assert m['header']['stamp'] == {'sec': 0, 'nanosec': stamp}
        assert m['header']['frame_id'] == 'odom' and m['child_frame_id'] == 'base_link'
        p, q = m['pose']['pose']['position'], m['pose']['pose']['orientation']
        assert (p['x'], p['y'], p['z']) == (x, y, 0.0)
        assert math.isclose(q['z'], math.sin(yaw / 2), abs_tol=1e-15)
        assert math.isclose(q['w'], math.cos(yaw / 2), abs_tol=1e-15)
        assert m['twist']['twist']['linear']['x'] == v
        assert m['twist']['twist']['angular']['z'] == omega
    transforms = [e for e in events if e['event'] == 'message' and e['topic'] == '/tf']
    for e in transforms:
        fields = protobuf_fields(base64.b64decode(e['base64']))
        if fields[3] == [b'base_link']:
            x, y = source.published[int(e['logTime'])][:2]
            translation = protobuf_fields(fields[4][0])
            assert (translation.get(1, [0.0])[0], translation.get(2, [0.0])[0]) == (x, y)


@pytest.mark.timeout(180)
def test_the_robot_description_and_the_wheel_joints_reach_a_client(live_view):
    """The URDF published latched before the client connects (as the plant does at start-up)
    reaches it as the CDR of a std_msgs/String; each /wheel_states turns the wheel links on /tf:
    base_link -> right/left_wheel_link at (0, -+b, r) of config/robot.yaml, rotated about y by
    the wheel's angle."""
    import yaml
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from wmr_common.codec import wheel_states_bytes
    from wmr_common.node_support import STEP_QOS

    robot = yaml.safe_load((Path(__file__).resolve().parents[1] / 'config' / 'robot.yaml')
                           .read_text())['/**']['ros__parameters']['robot']
    b, r = robot['b'], robot['r']
    urdf_text = '<?xml version="1.0"?>\n<robot name="stand-in"/>\n'
    port, log, domain = live_view
    with Peer(domain) as peer:
        description = peer.node.create_publisher(String, '/robot_description', QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        description.publish(String(data=urdf_text))
        wheels = peer.node.create_publisher(JointState, '/wheel_states', STEP_QOS)
        angles = {k * 1_000_000: (0.4 * k, -0.3 * k) for k in range(1, 6)}
        wheels.publish(wheel_states_bytes(0, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)))
        with FoxgloveClient(f'ws://127.0.0.1:{port}', subprotocols=['foxglove.websocket.v1']) as client:
            deadline = time.monotonic() + 30
            wanted = {'/robot_description', '/wheel_states', '/tf'}
            while time.monotonic() < deadline and not wanted <= set(client.channels):
                peer.spin_for(0.1)
                client._receive(0.1)
            channels = client.wait_for_channels(wanted, 5)
            assert channels['/robot_description']['schemaName'] == 'std_msgs/msg/String'
            client.subscribe(sorted(wanted))
            time.sleep(0.3)
            for stamp, (right, left) in angles.items():
                wheels.publish(wheel_states_bytes(stamp, (right, left), (0.0, 0.0), (0.0, 0.0)))
                peer.spin_for(0.15)

            def wheel_frames(messages):
                return {(t, protobuf_fields(p)[3][0]) for topic, t, p in messages if topic == '/tf'}

            def complete(messages):
                return ({(t, c) for t in angles for c in (b'right_wheel_link', b'left_wheel_link')}
                        <= wheel_frames(messages)
                        and any(m[0] == '/robot_description' for m in messages))
            messages = client.collect(complete, timeout=20)
    assert complete(messages), (sorted(wheel_frames(messages)), log.read_text())
    payload = next(p for topic, _, p in messages if topic == '/robot_description')
    assert deserialize_message(payload, String).data == urdf_text
    for topic, stamp, payload in messages:
        fields = protobuf_fields(payload) if topic == '/tf' else None
        if not fields or stamp not in angles or fields[3][0] == b'base_link':
            continue
        child = fields[3][0]
        assert fields[2] == [b'base_link']
        angle, y = ((angles[stamp][0], -b) if child == b'right_wheel_link'
                    else (angles[stamp][1], b))
        translation = protobuf_fields(fields[4][0])
        assert (translation.get(1, [0.0])[0], translation.get(2, [0.0])[0],
                translation.get(3, [0.0])[0]) == (0.0, y, r)
        rotation = protobuf_fields(fields[5][0])
        assert rotation.get(1, [0.0])[0] == 0.0 and rotation.get(3, [0.0])[0] == 0.0
        assert math.isclose(rotation.get(2, [0.0])[0], math.sin(angle / 2), abs_tol=1e-12)
        assert math.isclose(rotation.get(4, [0.0])[0], math.cos(angle / 2), abs_tol=1e-12)


@pytest.mark.timeout(120)
def test_stopping_with_clients_connected_closes_them_cleanly(tmp_path):
    """SIGINT while a client of each name is connected through the gate: both see the connection
    closed, the node exits 0 and logs no traceback."""
    domain = domain_id()
    log = tmp_path / 'live_view.log'
    process = start_node('run_live_view.sh', '--ros-args', '-p', 'live_view:port:=0',
                         domain=domain, log=log)
    try:
        port = wait_for_port(log, process)
        clients = [FoxgloveClient(f'ws://127.0.0.1:{port}', subprotocols=[name]).__enter__()
                   for name in ('foxglove.sdk.v1', 'foxglove.websocket.v1')]
        for client in clients:
            client.collect(lambda _: client.server_info is not None, timeout=10)
            assert client.server_info is not None
    finally:
        status = stop_node(process)
    for client in clients:
        client.collect(lambda _: False, timeout=5)   # until the server closes the connection
        assert client.closed
    text = log.read_text()
    assert status == 0, text
    assert 'Traceback' not in text and 'Exception in callback' not in text, text
