"""The live view as a process (scripts/run_live_view.sh): a Foxglove WebSocket client subscribes
per the protocol and receives the /odom messages a peer publishes as the CDR bytes rclpy
published (decoded here to the published message and numbers), the robot's pose as a foxglove.FrameTransform
odom -> base_link, the latched /reference_path although it connected after it was published, and
the server's time on the simulation clock. SIGINT stops the node with status 0. And ``run_scenario.sh --live-view`` runs it with a short graph:
the /odom a client receives are the bag's, and the live view stops with the graph, status 0."""
from __future__ import annotations

import math
import re
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from foxglove_client import FoxgloveClient, protobuf_fields  # noqa: E402
from scenario_process import (Peer, ScenarioRun, domain_id, odom_sequence, start_node,  # noqa: E402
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
    from wmr_common.codec import decode_odom, encode_odom, set_stamp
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
    with ScenarioRun(tmp_path / 'run', domain_id(), params=params, args=('--live-view',)) as run:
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
