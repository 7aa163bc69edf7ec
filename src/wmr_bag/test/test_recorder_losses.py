"""What the recorder cannot record, counted and said (real processes, real files): a recorder
frozen (SIGSTOP) while a publisher with a short history goes on, and a recorder whose disk fills
up (a 2 MiB tmpfs).

The expectations are the publisher's own: it numbers its messages 1..N (``position[0]``), so
the bag must hold a subset in order, and what is missing must be accounted for to the message.
"""
import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml

from wmr_bag import reader as br
from wmr_bag.loss import CUSTOM_DATA_KEY
from wmr_bag.recovery import recover

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bag_format import complete_chunk_messages  # noqa: E402
from test_recorder import domain, processes  # noqa: E402,F401  (the fixtures)

SOURCE = textwrap.dedent('''
    """Publishes /clock once a step and /wheel_states (position [i, ...]) with KEEP_LAST depth
    DEPTH, reliable, transient local; prints SUBSCRIBED once the recorder is matched, then
    publishes N steps at PERIOD s (printing FIRST after step N1 and LATE after step N2, if
    given), prints DONE N and stays."""
    import sys, time
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, HistoryPolicy, ReliabilityPolicy, DurabilityPolicy
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    def main():
        n, n1, depth, period, width = (int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]),
                                       float(sys.argv[4]), int(sys.argv[5]))
        n2 = int(sys.argv[6]) if len(sys.argv) > 6 else None
        rclpy.init()
        node = Node('source')
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        clock = node.create_publisher(Clock, '/clock', qos)
        joints = node.create_publisher(JointState, '/wheel_states', qos)
        def tick(i):
            t = i * 5_000_000
            clock.publish(Clock(clock=Time(sec=t // 10**9, nanosec=t % 10**9)))
        try:
            tick(1)
            while joints.get_subscription_count() == 0:
                rclpy.spin_once(node, timeout_sec=0.01)
            time.sleep(0.5)
            print('SUBSCRIBED', flush=True)
            for i in range(1, n + 1):
                joints.publish(JointState(name=['r', 'l'], position=[float(i)] + [0.5] * width))
                time.sleep(period)
                if i == n1:
                    print('FIRST', flush=True)
                if i == n2:
                    print('LATE', flush=True)
            print('DONE', n, flush=True)
            rclpy.spin(node)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            node.destroy_node()
            rclpy.try_shutdown()

    main()
''')


def start_source(processes, *args):
    script = processes.tmp_path / 'loss_source.py'
    script.write_text(SOURCE)
    return processes._start('source', [sys.executable, str(script), *map(str, args)])


def positions(bag, topic='/wheel_states'):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    return [int(deserialize_message(m.data, JointState).position[0])
            for m in br.iter_raw(str(bag), [topic])]


def test_a_frozen_recorder_counts_every_message_it_missed(tmp_path, processes):
    """Frozen from the 200th message to the 1200th (a publisher history of 10): the bag holds
    fewer than 1400, and recorded + skipped (the sequence gaps, DDS-reported losses among them)
    is exactly the number missing, with a reason, in metadata.yaml and in the recorder's log.
    Each message carries 8 kB, so that the transport's buffers (the shared-memory segment, a
    socket's) cannot hold the freeze's messages either; and the freeze is counted in messages,
    not seconds, so a loaded machine that lets the source publish slowly does not shorten it (a
    freeze of a fixed 1.5 s once, in a full suite, lost only 3 of 1500). The last 300 go out
    live, the end among them."""
    n, depth = 1500, 10
    bag = tmp_path / 'bag'
    recorder = processes.recorder(f'output:={bag}', 'history_depth:=5', 'chunk_size:=16384',
                                  'topics:=[/clock, /wheel_states]')
    source = start_source(processes, n, 200, depth, 0.002, 1000, 1200)
    processes.wait_line(source, 'SUBSCRIBED')
    processes.wait_line(source, 'FIRST')
    os.killpg(recorder.pid, signal.SIGSTOP)
    try:
        processes.wait_line(source, 'LATE', timeout=120)
    finally:
        os.killpg(recorder.pid, signal.SIGCONT)
    processes.wait_line(source, 'DONE', timeout=120)
    time.sleep(1.0)
    processes.signal(recorder, signal.SIGINT)
    assert recorder.wait(timeout=20) == 0, recorder.log_path.read_text()
    log = recorder.log_path.read_text()

    got = positions(bag)
    assert got == sorted(got) and len(set(got)) == len(got) and got[0] == 1
    assert got[-1] == n                      # the end came through
    print(f'recorder frozen: {len(got)} of {n} recorded')
    assert len(got) < n - 100                # the freeze lost messages (1000 out, depths 10 and 5)
    with open(bag / 'metadata.yaml', encoding='utf-8') as f:
        info = yaml.safe_load(f)['rosbag2_bagfile_information']
    table = json.loads(info['custom_data'][CUSTOM_DATA_KEY])
    row = table['/wheel_states']
    assert row['recorded'] == len(got)
    assert row['skipped'] == n - len(got)     # every missing message accounted for
    assert row['before_first'] == 0 and row['unwritten'] == 0
    # Where each missing message went: overwritten in the publisher's history of 10 (DDS says so)
    # or dropped from the recorder's full history (DDS does not); which, depends on where the
    # samples waited during the freeze.
    assert 0 <= row['lost_dds'] <= row['skipped']
    assert row['depth'] == 5                    # history_depth (DDS reports no publisher depth)
    dropped = row['skipped'] - row['lost_dds']
    assert (f"{row['lost_dds']} reported lost by DDS" in row['reason']) == (row['lost_dds'] > 0)
    assert (f'{dropped} dropped from the recorder\'s subscription history (depth 5)'
            in row['reason']) == (dropped > 0), row['reason']
    assert f"/wheel_states: {len(got)} messages" in log and 'missing:' in log
    # rosbags, which checks metadata.yaml, opens it with the custom data
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        assert {c.topic: c.msgcount for c in reader.connections}['/wheel_states'] == len(got)


def test_an_unloaded_recorder_says_zero_lost(tmp_path, processes):
    n = 300
    bag = tmp_path / 'bag'
    recorder = processes.recorder(f'output:={bag}', 'topics:=[/clock, /wheel_states]')
    source = start_source(processes, n, 10, 1000, 0.002, 4)
    processes.wait_line(source, 'SUBSCRIBED')
    processes.wait_line(source, 'DONE')
    time.sleep(1.0)
    processes.signal(recorder, signal.SIGINT)
    assert recorder.wait(timeout=20) == 0
    assert positions(bag) == list(range(1, n + 1))
    with open(bag / 'metadata.yaml', encoding='utf-8') as f:
        info = yaml.safe_load(f)['rosbag2_bagfile_information']
    row = json.loads(info['custom_data'][CUSTOM_DATA_KEY])['/wheel_states']
    assert row == {'depth': 1000, 'recorded': n, 'lost_dds': 0, 'skipped': 0, 'before_first': 0,
                   'unwritten': 0, 'reason': ''}


@pytest.fixture
def small_disk(tmp_path):
    """A 2 MiB tmpfs (the tests run as root)."""
    mount = tmp_path / 'disk'
    mount.mkdir()
    done = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=2m', 'tmpfs', str(mount)],
                          capture_output=True, text=True)
    assert done.returncode == 0, f'cannot mount a tmpfs here: {done.stderr.strip()}'
    yield mount
    subprocess.run(['umount', '-l', str(mount)], check=False)


def test_a_full_disk_stops_the_recorder_with_one_line_and_the_bag_recovers(tmp_path, processes,
                                                                           small_disk):
    """Messages of about 2 KiB, uncompressed 32 KiB chunks, on 2 MiB: the recorder stops by
    itself (exit 1) with one error line naming the bag and ENOSPC; the complete chunks hold an
    unbroken prefix of what was published, and recovery makes a bag of them that the mcap reader
    opens."""
    from mcap_ros2.reader import read_ros2_messages
    bag = small_disk / 'bag'
    recorder = processes.recorder(f'output:={bag}', 'compression:=none', 'chunk_size:=32768',
                                  'topics:=[/clock, /wheel_states]')
    source = start_source(processes, 3000, 10, 1000, 0.002, 250)
    processes.wait_line(source, 'SUBSCRIBED')
    status = recorder.wait(timeout=60)       # no signal: it stops by itself
    log = recorder.log_path.read_text()
    assert status == 1, log
    errors = [line for line in log.splitlines() if 'ERROR' in line or 'error' in line]
    strerror = os.strerror(errno.ENOSPC)
    assert any(f"cannot write the bag '{bag}': {strerror}: recording stopped" in line
               for line in errors), log
    assert 'Traceback' not in log
    assert 'wmr_bag.recovery' in log
    assert os.listdir(bag) == ['bag_0.mcap']  # no metadata.yaml: the bag was not finalized
    data = (bag / 'bag_0.mcap').read_bytes()

    report = recover(str(bag / 'bag_0.mcap'), str(tmp_path / 'saved'))
    assert not report.complete and report.chunks > 0
    assert report.message_count == complete_chunk_messages(data) > 0
    got = positions(tmp_path / 'saved')
    assert got == list(range(1, len(got) + 1)) and len(got) > 100  # every message up to there
    assert len(list(read_ros2_messages(str(tmp_path / 'saved' / 'saved_0.mcap')))) == \
        report.message_count
