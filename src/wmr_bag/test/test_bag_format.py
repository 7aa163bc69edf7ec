"""The bag layout against rosbag2's formats and against readers written by others (rosbags,
mcap-ros2-support, the mcap library), and the salvage of truncated files.

Expected values come from elsewhere than the code under test: definition trees from the rclpy
message classes' own field lists, QoS text from the yaml-cpp output rosbag2 produces, the
metadata mapping from rosbag2's version-9 layout, chunk completeness from a record walk written
here.
"""
import os
import re
import struct
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr_bag import reader as br
from wmr_bag.definitions import MessageDefinition, message_definition, share_lookup
from wmr_bag.errors import BagFormatError, BagReadError
from wmr_bag.metadata import BagSummary, TopicRecord, render_metadata_yaml
from wmr_bag.qos import (QosProfile, RequestedQos, adapt_request_to_offers, parse_qos_profiles,
                         render_qos_profiles)
from wmr_bag.recovery import recover
from wmr_bag.writer import COMPRESSIONS, BagWriter, check_new_bag_directory, mcap_file_name

INFINITE_NS = 9223372036854775807  # RMW_DURATION_INFINITE, as rclpy reports it


def share_directory(package):
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        return get_package_share_directory(package)
    except PackageNotFoundError:
        return None


LOOKUP = share_lookup(share_directory)


# -- definitions ---------------------------------------------------------------------------

def dependency_tree(type_name):
    """pkg/Type names reachable from a message class's fields, from rclpy's own field lists."""
    from wmr_bag.reader import message_class
    found = set()

    def walk(cls):
        for field_type in cls.get_fields_and_field_types().values():
            base = re.sub(r'^sequence<(.*?)(, \d+)?>$', r'\1', field_type)
            base = re.sub(r'\[\d+\]$', '', base)
            if '/' in base and base not in found:
                found.add(base)
                package, name = base.split('/')
                walk(message_class(f'{package}/msg/{name}'))

    walk(message_class(type_name))
    return found


def blocks(text):
    """(name, body) for every dependency block of a ros2msg schema."""
    parts = text.split('\n' + '=' * 80 + '\n')
    out = []
    for part in parts[1:]:
        head, _, body = part.partition('\n')
        assert head.startswith('MSG: '), head
        out.append((head[5:], body))
    return parts[0], out


TYPES = ['nav_msgs/msg/Odometry', 'sensor_msgs/msg/JointState', 'diagnostic_msgs/msg/DiagnosticArray',
         'trajectory_msgs/msg/MultiDOFJointTrajectory', 'rosgraph_msgs/msg/Clock',
         'rcl_interfaces/msg/Log', 'rcl_interfaces/msg/ParameterEvent']


@pytest.mark.parametrize('type_name', TYPES)
def test_definition_holds_each_dependency_once_with_its_msg_text(type_name):
    definition = message_definition(type_name, LOOKUP)
    assert definition.encoding == 'ros2msg'
    root, deps = blocks(definition.text)
    package, _, name = type_name.split('/')
    assert root == LOOKUP(package, 'msg', name, '.msg')
    names = [n for n, _ in deps]
    assert len(names) == len(set(names))
    assert set(names) == dependency_tree(type_name)
    for dep, body in deps:
        dep_package, dep_name = dep.split('/')
        text = LOOKUP(dep_package, 'msg', dep_name, '.msg')
        assert body.startswith(text)  # its own dependencies may follow


def test_odometry_definition_is_depth_first_in_sorted_order():
    _, deps = blocks(message_definition('nav_msgs/msg/Odometry', LOOKUP).text)
    assert [n for n, _ in deps] == [
        'geometry_msgs/PoseWithCovariance', 'geometry_msgs/Pose', 'geometry_msgs/Point',
        'geometry_msgs/Quaternion', 'geometry_msgs/TwistWithCovariance', 'geometry_msgs/Twist',
        'geometry_msgs/Vector3', 'std_msgs/Header', 'builtin_interfaces/Time']


def fake_lookup(files):
    def lookup(package, folder, name, ext):
        return files.get(f'{package}/{folder}/{name}{ext}')
    return lookup


def test_definition_rules_on_a_made_up_package():
    files = {
        'a/msg/Top.msg': '# comment: Foo bar\nuint8 K=3\nBar[] bars\nb/Baz[<=4] bazes\nBar one\nstring<=5 s\n',
        'a/msg/Bar.msg': 'b/Baz baz\nint32 x\n',
        'b/msg/Baz.msg': 'float64 y 0.5\n',
    }
    text = message_definition('a/msg/Top', fake_lookup(files)).text
    sep = '=' * 80
    assert text == (files['a/msg/Top.msg'] + f'\n{sep}\nMSG: a/Bar\n' + files['a/msg/Bar.msg']
                    + f'\n{sep}\nMSG: b/Baz\n' + files['b/msg/Baz.msg'])


def test_missing_msg_falls_back_to_idl_then_unknown():
    files = {'a/msg/Top.msg': 'a/Gone g\n', 'a/msg/Top.idl': '#include "a/msg/Gone.idl"\nmodule a {};\n',
             'a/msg/Gone.idl': 'module a { struct Gone {}; };\n'}
    definition = message_definition('a/msg/Top', fake_lookup(files))
    sep = '=' * 80
    assert definition.encoding == 'ros2idl'
    assert definition.text == (f'{sep}\nIDL: a/msg/Top\n' + files['a/msg/Top.idl']
                               + f'\n{sep}\nIDL: a/msg/Gone\n' + files['a/msg/Gone.idl'])
    assert message_definition('a/msg/None', fake_lookup({})) == MessageDefinition(
        'a/msg/None', 'unknown', '')


def test_mcap_ros2_parses_our_schema_text():
    from mcap_ros2._dynamic import generate_dynamic
    for type_name in TYPES:
        definition = message_definition(type_name, LOOKUP)
        assert generate_dynamic(type_name, definition.text)


# -- QoS and metadata YAML -------------------------------------------------------------------

STEP_OFFER = QosProfile.from_policy_values(3, 0, 1, 1, INFINITE_NS, INFINITE_NS, 1, INFINITE_NS, False)

# What rosbag2 (Jazzy) writes into the channel metadata for a Fast DDS publisher offering
# reliable + transient local (history is not carried by discovery: unknown, depth 0).
ROSBAG2_QOS_TEXT = """- history: unknown
  depth: 0
  reliability: reliable
  durability: transient_local
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""


def test_qos_text_is_rosbag2s():
    assert render_qos_profiles([STEP_OFFER]) == ROSBAG2_QOS_TEXT
    assert render_qos_profiles([]) == '[]'
    assert parse_qos_profiles(ROSBAG2_QOS_TEXT) == [STEP_OFFER]


def test_rosbags_reads_our_qos_text():
    from rosbags.interfaces import QosDurability, QosHistory, QosReliability
    from rosbags.rosbag2.metadata import parse_qos
    (qos,) = parse_qos(render_qos_profiles([STEP_OFFER]))
    assert qos.history == QosHistory.UNKNOWN and qos.depth == 0
    assert qos.reliability == QosReliability.RELIABLE
    assert qos.durability == QosDurability.TRANSIENT_LOCAL
    assert (qos.deadline.sec, qos.deadline.nsec) == (9223372036, 854775807)


def test_version_8_numbers_read_as_names():
    node = yaml.safe_load(ROSBAG2_QOS_TEXT)[0]
    node.update(history=1, reliability=2, durability=2, liveliness=1)
    (profile,) = parse_qos_profiles([node])
    assert (profile.history, profile.reliability, profile.durability) == ('keep_last', 'best_effort', 'volatile')


def summary_of(topics, start=1_000, duration=500):
    return BagSummary('run_0.mcap', topics, start, duration)


def test_metadata_yaml_layout():
    topics = [TopicRecord('/odom', 'nav_msgs/msg/Odometry', (STEP_OFFER,), 'RIHS01_' + 'ab' * 32,
                          message_count=7),
              TopicRecord('/rosout', 'rcl_interfaces/msg/Log', (), '', message_count=2)]
    text = render_metadata_yaml(summary_of(topics))
    document = yaml.safe_load(text)
    assert list(document) == ['rosbag2_bagfile_information']
    info = document['rosbag2_bagfile_information']
    # rosbag2_storage's yaml.hpp, version 9: the keys in the order it writes them, and their values
    assert list(info) == [
        'version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
        'topics_with_message_count', 'compression_format', 'compression_mode',
        'relative_file_paths', 'files', 'custom_data', 'ros_distro']
    assert info == {
        'version': 9,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': 500},
        'starting_time': {'nanoseconds_since_epoch': 1000},
        'message_count': 9,
        'topics_with_message_count': [
            {'topic_metadata': {'name': '/odom', 'type': 'nav_msgs/msg/Odometry',
                                'serialization_format': 'cdr',
                                'offered_qos_profiles': yaml.safe_load(ROSBAG2_QOS_TEXT),
                                'type_description_hash': 'RIHS01_' + 'ab' * 32},
             'message_count': 7},
            {'topic_metadata': {'name': '/rosout', 'type': 'rcl_interfaces/msg/Log',
                                'serialization_format': 'cdr', 'offered_qos_profiles': [],
                                'type_description_hash': ''},
             'message_count': 2}],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': ['run_0.mcap'],
        'files': [{'path': 'run_0.mcap', 'starting_time': {'nanoseconds_since_epoch': 1000},
                   'duration': {'nanoseconds': 500}, 'message_count': 9}],
        'custom_data': None,
        'ros_distro': 'jazzy',
    }


# -- directories -----------------------------------------------------------------------------

def test_bag_directory_rules(tmp_path):
    with pytest.raises(BagFormatError, match='empty string'):
        check_new_bag_directory('')
    (tmp_path / 'full').mkdir()
    (tmp_path / 'full' / 'x').write_text('x')
    with pytest.raises(BagFormatError, match='not empty'):
        check_new_bag_directory(str(tmp_path / 'full'))
    (tmp_path / 'file').write_text('x')
    with pytest.raises(BagFormatError, match='not a directory'):
        check_new_bag_directory(str(tmp_path / 'file'))
    (tmp_path / 'empty').mkdir()
    assert check_new_bag_directory(str(tmp_path / 'empty')) == str(tmp_path / 'empty')
    assert mcap_file_name(str(tmp_path / 'run1') + '/') == 'run1_0.mcap'


def test_request_adapts_to_offers():
    volatile = QosProfile('keep_last', 10, 'reliable', 'volatile', 0, 0, 'automatic', 0, False)
    best_effort = QosProfile('keep_last', 5000, 'best_effort', 'volatile', 0, 0, 'automatic', 0, False)
    assert adapt_request_to_offers('/a', [STEP_OFFER, STEP_OFFER]) == RequestedQos(True, True, 1000)
    mixed = adapt_request_to_offers('/a', [STEP_OFFER, volatile])
    assert (mixed.reliable, mixed.transient_local, len(mixed.warnings)) == (True, False, 1)
    deep = adapt_request_to_offers('/a', [volatile, best_effort])
    assert (deep.reliable, deep.transient_local, deep.depth) == (False, False, 5000)


# -- writing and reading ---------------------------------------------------------------------

def sample_messages(n):
    """(topic, type, message) triples with distinct contents."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from nav_msgs.msg import Odometry
    out = []
    for i in range(n):
        odom = Odometry()
        odom.header.stamp.sec, odom.header.stamp.nanosec = i // 200, (i % 200) * 5_000_000
        odom.header.frame_id, odom.child_frame_id = 'odom', 'base_link'
        odom.pose.pose.position.x = 0.01 * i
        odom.twist.covariance[35] = float(i)
        out.append(('/odom', 'nav_msgs/msg/Odometry', odom))
        if i % 3 == 0:
            state = DiagnosticArray()
            state.header.stamp = odom.header.stamp
            state.status = [DiagnosticStatus(name='mode', message=f'm{i}',
                                             values=[KeyValue(key='step', value=str(i))])]
            out.append(('/supervisor/state', 'diagnostic_msgs/msg/DiagnosticArray', state))
    return out


def type_hash(type_name):
    """The REP-2011 hash of a type, as the rosbags Jazzy type store computes it."""
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY).hash_rihs01(type_name)


def write_bag(bag_dir, messages, compression='zstd', chunk_size=4096, close=True):
    """Write ``messages`` (serialized with rclpy) to a bag; the writer and the bytes written.

    rclpy's serialization leaves alignment padding uninitialized, so the same message serialized
    twice can differ in those bytes: comparisons use the bytes actually written."""
    from rclpy.serialization import serialize_message
    writer = BagWriter(str(bag_dir), compression=compression, chunk_size=chunk_size)
    written = []
    for k, (topic, type_name, msg) in enumerate(messages):
        if not writer.has_topic(topic):
            writer.add_topic(topic, type_name, message_definition(type_name, LOOKUP), [STEP_OFFER],
                             type_hash(type_name))
        data = bytes(serialize_message(msg))
        writer.write(topic, data, 1_000_000 + k, 5_000_000 + k)
        written.append(data)
    if close:
        writer.close()
    else:
        writer.abandon()
    return writer, written


@pytest.mark.parametrize('compression', COMPRESSIONS)
def test_written_bag_reads_with_rosbags_mcap_and_ours(tmp_path, compression):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader
    from mcap.reader import make_reader
    from mcap_ros2.reader import read_ros2_messages

    messages = sample_messages(120)
    bag = tmp_path / 'run'
    _, written = write_bag(bag, messages, compression)
    assert sorted(os.listdir(bag)) == ['metadata.yaml', 'run_0.mcap']
    expected_counts = {'/odom': 120, '/supervisor/state': 40}

    with Reader(bag) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == expected_counts
        assert reader.message_count == 160
    with AnyReader([bag]) as reader:
        decoded = [(c.topic, reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages()]
    assert [t for t, _ in decoded] == [t for t, _, _ in messages]
    for (_, ours), (_, _, published) in zip(decoded, messages):
        assert ours.header.stamp.nanosec == published.header.stamp.nanosec
    odoms = [m for t, m in decoded if t == '/odom']
    assert [o.pose.pose.position.x for o in odoms] == [0.01 * i for i in range(120)]

    ros2 = list(read_ros2_messages(str(bag / 'run_0.mcap')))
    assert [m.channel.topic for m in ros2] == [t for t, _, _ in messages]
    assert [m.ros_msg.twist.covariance[35] for m in ros2 if m.channel.topic == '/odom'] == \
        [float(i) for i in range(120)]

    with open(bag / 'run_0.mcap', 'rb') as stream:
        mcap = make_reader(stream)
        assert mcap.get_header().profile == 'ros2'
        summary = mcap.get_summary()
        (meta,) = list(mcap.iter_metadata())
    assert meta.name == 'rosbag2'
    assert yaml.safe_load(meta.metadata['serialized_metadata']) == \
        yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert {summary.schemas[c.schema_id].encoding for c in summary.channels.values()} == {'ros2msg'}
    assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
    assert len(summary.chunk_indexes) > 3
    assert {i.compression for i in summary.chunk_indexes} == {'' if compression == 'none' else compression}

    raw = list(br.iter_raw(str(bag)))
    assert [r.data for r in raw] == written
    assert br.message_counts(str(bag)) == expected_counts
    assert br.topics(str(bag / 'run_0.mcap')) == {
        '/odom': 'nav_msgs/msg/Odometry', '/supervisor/state': 'diagnostic_msgs/msg/DiagnosticArray'}
    states = list(br.iter_messages(str(bag), topics=['/supervisor/state']))
    assert [m.message.status[0].values[0].value for m in states] == [str(i) for i in range(0, 120, 3)]


# -- salvage ------------------------------------------------------------------------------

def complete_chunk_messages(data):
    """Messages in the chunks that lie wholly inside ``data`` (an MCAP prefix), by a record walk
    written from the MCAP specification: opcode u8, length u64, body; a chunk (0x06) body is
    start u64, end u64, uncompressed size u64, crc u32, compression string, records u64 + bytes."""
    import lz4.frame
    import zstandard
    count, offset = 0, 8
    while offset + 9 <= len(data):
        opcode, length = struct.unpack_from('<BQ', data, offset)
        if offset + 9 + length > len(data):
            break
        if opcode == 0x06:
            body = offset + 9
            size = struct.unpack_from('<Q', data, body + 16)[0]
            clen = struct.unpack_from('<I', data, body + 28)[0]
            compression = data[body + 32:body + 32 + clen].decode()
            rlen = struct.unpack_from('<Q', data, body + 32 + clen)[0]
            records = data[body + 40 + clen:body + 40 + clen + rlen]
            if compression == 'zstd':
                records = zstandard.ZstdDecompressor().decompress(records, max_output_size=size)
            elif compression == 'lz4':
                records = lz4.frame.decompress(records)
            inner = 0
            while inner < len(records):
                op, ln = struct.unpack_from('<BQ', records, inner)
                count += op == 0x05
                inner += 9 + ln
        offset += 9 + length
    return count


@settings(max_examples=25, deadline=None)
@given(st.floats(0.0, 1.0))
def test_recover_keeps_exactly_the_complete_chunks(tmp_path_factory, fraction):
    base = tmp_path_factory.mktemp('salvage')
    messages = sample_messages(150)
    writer, written = write_bag(base / 'full', messages, chunk_size=3000, close=False)
    data = Path(writer.mcap_path).read_bytes()
    header_end = 8 + 9 + struct.unpack_from('<Q', data, 9)[0]
    cut = header_end + int(fraction * (len(data) - header_end))
    broken = base / 'broken.mcap'
    broken.write_bytes(data[:cut])
    report = recover(str(broken), str(base / 'saved'))
    expected = complete_chunk_messages(data[:cut])
    assert report.message_count == expected and not report.complete
    saved = list(br.iter_raw(str(base / 'saved'), log_time_order=False))
    assert len(saved) == expected
    # A prefix: the first `expected` messages written, in order, bytes unchanged.
    assert [r.data for r in saved] == written[:expected]
    from rosbags.rosbag2 import Reader
    with Reader(base / 'saved') as reader:
        assert reader.message_count == expected


def test_recover_refuses_a_file_cut_inside_its_header(tmp_path):
    writer, _ = write_bag(tmp_path / 'cut', sample_messages(3), close=False)
    (tmp_path / 'head.mcap').write_bytes(Path(writer.mcap_path).read_bytes()[:20])
    with pytest.raises(BagReadError, match='header'):
        recover(str(tmp_path / 'head.mcap'), str(tmp_path / 'out'))
    assert not (tmp_path / 'out').exists()


def test_recover_of_a_complete_file_copies_everything(tmp_path):
    write_bag(tmp_path / 'ok', sample_messages(30))
    report = recover(str(tmp_path / 'ok' / 'ok_0.mcap'), str(tmp_path / 'copy'))
    assert report.complete and report.message_count == 40
    assert br.message_counts(str(tmp_path / 'copy')) == br.message_counts(str(tmp_path / 'ok'))


def test_a_truncated_file_is_refused_by_the_reader_with_advice(tmp_path):
    writer, _ = write_bag(tmp_path / 'cut', sample_messages(60), close=False)
    with pytest.raises(BagReadError, match='wmr_bag.recovery'):
        list(br.iter_raw(writer.mcap_path))


def run_recover(*args):
    return subprocess.run([sys.executable, '-m', 'wmr_bag.recovery', *map(str, args)],
                          capture_output=True, text=True, timeout=60)


def test_recover_command(tmp_path):
    writer, _ = write_bag(tmp_path / 'killed', sample_messages(90), close=False)
    done = run_recover(writer.mcap_path, tmp_path / 'saved')
    assert done.returncode == 0, done.stderr
    assert 'recovered' in done.stdout and (tmp_path / 'saved' / 'metadata.yaml').exists()
    # a bag directory holding the file is accepted too
    assert run_recover(tmp_path / 'killed', tmp_path / 'saved2').returncode == 0

    (tmp_path / 'text.mcap').write_text('not an mcap file')
    cases = [(tmp_path / 'missing.mcap', tmp_path / 'out1'),
             (tmp_path / 'text.mcap', tmp_path / 'out2'),
             (writer.mcap_path, tmp_path / 'saved')]          # output exists and is not empty
    for source, output in cases:
        done = run_recover(source, output)
        assert done.returncode == 1
        assert len(done.stderr.strip().splitlines()) == 1 and 'Traceback' not in done.stderr
        assert 'error:' in done.stderr
    assert not (tmp_path / 'out1').exists() and not (tmp_path / 'out2').exists()
    assert run_recover().returncode == 2


def test_a_file_that_is_not_mcap_gets_no_salvage_advice(tmp_path):
    (tmp_path / 'notes.mcap').write_text('results, not a recording')
    with pytest.raises(BagReadError, match='not an MCAP file') as caught:
        list(br.iter_raw(str(tmp_path / 'notes.mcap')))
    assert 'recovery' not in str(caught.value)
