"""Reading rosbag2 MCAP bags (the recorder's, or rosbag2's own), and salvaging a bag whose
recorder was killed.

* :func:`iter_raw` yields ``(topic, type, log_time_ns, data)`` -- the serialized CDR bytes as
  recorded -- from a bag directory or an ``.mcap`` file, without ROS;
* :func:`iter_messages` yields the same with ``data`` deserialized into the ROS message class
  (needs rclpy and the message packages, imported only when called);
* :func:`topics`, :func:`message_counts` and :func:`read_metadata` describe a bag;
* :func:`recover` copies the complete chunks of a truncated ``.mcap`` (a recorder killed with
  SIGKILL leaves no summary) into a new, finalized bag directory with ``metadata.yaml``.

Bad input raises :class:`BagReadError`.
"""
from __future__ import annotations

import glob
import importlib
import os
import struct
from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator, NamedTuple, Optional

import yaml

from .bag_format import (CHANNEL_QOS_KEY, CHANNEL_TYPE_HASH_KEY, METADATA_FILE, BagFormatError,
                         BagWriter, MessageDefinition, check_new_bag_directory, parse_qos_profiles,
                         parse_type_name, DefinitionNotFoundError)


class BagReadError(ValueError):
    """A path is not a readable bag, or a bag cannot be recovered as asked."""


class RawMessage(NamedTuple):
    """One recorded message: ``data`` is the serialized (CDR) message as received."""

    topic: str
    type: str
    log_time_ns: int
    data: bytes


class DecodedMessage(NamedTuple):
    """One recorded message deserialized into its ROS message class."""

    topic: str
    type: str
    log_time_ns: int
    message: Any


# -- locating and describing a bag ----------------------------------------------------------------

def read_metadata(bag_dir: str) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of ``<bag_dir>/metadata.yaml``."""
    path = os.path.join(bag_dir, METADATA_FILE)
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
    except OSError as exc:
        raise BagReadError(f"cannot read '{path}': {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise BagReadError(f"'{path}' is not valid YAML: {exc}") from None
    if not isinstance(document, dict) or not isinstance(
            document.get('rosbag2_bagfile_information'), dict):
        raise BagReadError(f"'{path}' has no rosbag2_bagfile_information")
    return document['rosbag2_bagfile_information']


def mcap_path(path: str) -> str:
    """The MCAP file of a bag: ``path`` itself if it is a file; for a bag directory, the file that
    ``metadata.yaml`` names (or, without metadata.yaml, the directory's only ``.mcap``)."""
    if os.path.isfile(path):
        return path
    if not os.path.isdir(path):
        raise BagReadError(f"'{path}' is neither a bag directory nor an MCAP file")
    if os.path.exists(os.path.join(path, METADATA_FILE)):
        info = read_metadata(path)
        if info.get('storage_identifier') != 'mcap':
            raise BagReadError(f"'{path}' is a {info.get('storage_identifier')!r} bag, not mcap")
        files = info.get('relative_file_paths') or []
        if len(files) != 1:
            raise BagReadError(f"'{path}' is split into {len(files)} files; one is supported")
        candidate = os.path.join(path, files[0])
        if not os.path.isfile(candidate):
            raise BagReadError(f"'{candidate}', named in metadata.yaml, does not exist")
        return candidate
    found = sorted(glob.glob(os.path.join(path, '*.mcap')))
    if len(found) != 1:
        raise BagReadError(f"'{path}' has no metadata.yaml and {len(found)} .mcap files")
    return found[0]


def _open_reader(path: str):
    from mcap.reader import make_reader
    file_path = mcap_path(path)
    try:
        stream = open(file_path, 'rb')
    except OSError as exc:
        raise BagReadError(f"cannot open '{file_path}': {exc.strerror}") from None
    try:
        reader = make_reader(stream)
        summary = reader.get_summary()
    except Exception as exc:  # noqa: BLE001 - any mcap parse failure is a bad file
        stream.close()
        raise BagReadError(
            f"'{file_path}' is not a finalized MCAP file ({type(exc).__name__}: {exc}); if its "
            'recorder was killed, salvage it with: python -m wmr_analysis.bag_recover '
            f'{file_path} NEW_BAG_DIR') from None
    if summary is None:
        stream.close()
        raise BagReadError(f"'{file_path}' has no summary section; salvage it with: "
                           f'python -m wmr_analysis.bag_recover {file_path} NEW_BAG_DIR')
    return stream, reader, summary


def topics(path: str) -> dict[str, str]:
    """Topic name -> type name of every channel in the bag."""
    stream, _, summary = _open_reader(path)
    with stream:
        return {c.topic: (summary.schemas[c.schema_id].name if c.schema_id in summary.schemas else '')
                for c in summary.channels.values()}


def message_counts(path: str) -> dict[str, int]:
    """Topic name -> number of messages, from the MCAP statistics (every channel, zeros too)."""
    stream, _, summary = _open_reader(path)
    with stream:
        if summary.statistics is None:
            raise BagReadError(f"'{path}' has no statistics record")
        counts = summary.statistics.channel_message_counts
        return {c.topic: counts.get(cid, 0) for cid, c in summary.channels.items()}


# -- reading messages --------------------------------------------------------------------------

def iter_raw(path: str, topics: Optional[Iterable[str]] = None,
             log_time_order: bool = True) -> Iterator[RawMessage]:
    """The messages of a bag directory or ``.mcap`` file, in log-time order (or file order).

    ``topics`` restricts to those topic names.
    """
    stream, reader, _ = _open_reader(path)
    wanted = None if topics is None else list(topics)
    with stream:
        try:
            for schema, channel, message in reader.iter_messages(
                    topics=wanted, log_time_order=log_time_order):
                yield RawMessage(channel.topic, schema.name if schema else '', message.log_time,
                                 message.data)
        except BagReadError:
            raise
        except Exception as exc:  # noqa: BLE001
            raise BagReadError(f"'{path}' is damaged ({type(exc).__name__}: {exc})") from None


def message_class(type_name: str):
    """The Python class of a ROS message type (``pkg/msg/Type``); needs the message package."""
    try:
        from rosidl_runtime_py.utilities import get_message
    except ImportError:
        get_message = None
    try:
        if get_message is not None:
            return get_message(type_name)
        package, folder, base = parse_type_name(type_name)
        return getattr(importlib.import_module(f'{package}.{folder}'), base)
    except (ImportError, AttributeError, ValueError, DefinitionNotFoundError) as exc:
        raise BagReadError(f"message type '{type_name}' is not available here ({exc})") from None


def iter_messages(path: str, topics: Optional[Iterable[str]] = None,
                  log_time_order: bool = True) -> Iterator[DecodedMessage]:
    """As :func:`iter_raw`, each message deserialized with ``rclpy.serialization``."""
    from rclpy.serialization import deserialize_message
    classes: dict[str, Any] = {}
    for raw in iter_raw(path, topics, log_time_order):
        if raw.type not in classes:
            classes[raw.type] = message_class(raw.type)
        yield DecodedMessage(raw.topic, raw.type, raw.log_time_ns,
                             deserialize_message(raw.data, classes[raw.type]))


# -- salvaging a truncated file --------------------------------------------------------------------

@dataclass
class RecoveryReport:
    """What :func:`recover` kept: ``complete`` is True if the source had its footer (it was not
    truncated); ``stopped`` says where and why reading ended otherwise."""

    source: str
    bag_dir: str
    chunks: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    complete: bool = False
    stopped: str = ''
    bytes_used: int = 0
    bytes_total: int = 0

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())


def recover(src_mcap: str, dst_dir: str, compression: str = 'zstd',
            chunk_size: int = 1024 * 1024) -> RecoveryReport:
    """Copy every complete chunk of ``src_mcap`` into a new bag directory ``dst_dir``.

    The source is read record by record from the start; reading stops at the first record that
    is cut short or fails its CRC (the chunk being written when the recorder was killed). Every
    message of the chunks before it is written, in order, with its log and publish times, to
    ``dst_dir/<name>_0.mcap`` with the source's schemas and channels; the new file is finalized and
    ``metadata.yaml`` written. ``dst_dir`` must not exist or be empty.

    Raises BagReadError if the source is not an MCAP file or ``dst_dir`` cannot be created.
    """
    from mcap.exceptions import EndOfFile, InvalidMagic
    from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    if not os.path.isfile(src_mcap):
        raise BagReadError(f"'{src_mcap}' is not a file")
    try:
        stream = open(src_mcap, 'rb')
    except OSError as exc:
        raise BagReadError(f"cannot open '{src_mcap}': {exc.strerror}") from None
    with stream:
        records = StreamReader(stream, emit_chunks=True, record_size_limit=2**31).records
        try:
            header = next(records)
        except (InvalidMagic, StopIteration):
            raise BagReadError(f"'{src_mcap}' is not an MCAP file (bad magic)") from None
        except Exception as exc:  # noqa: BLE001
            raise BagReadError(f"'{src_mcap}' has no readable MCAP header ({exc})") from None
        if not isinstance(header, Header):
            raise BagReadError(f"'{src_mcap}' does not start with an MCAP header")
        try:
            check_new_bag_directory(dst_dir)
            writer = BagWriter(dst_dir, compression=compression, chunk_size=chunk_size)
        except (BagFormatError, OSError) as exc:
            raise BagReadError(f'cannot create the recovered bag: {exc}') from None
        report = RecoveryReport(os.path.abspath(src_mcap), writer.path,
                                bytes_total=os.path.getsize(src_mcap))
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}

        def add_channel(channel: Channel) -> None:
            channels[channel.id] = channel
            if writer.has_topic(channel.topic):
                return
            schema = schemas.get(channel.schema_id)
            definition = (MessageDefinition(schema.name, schema.encoding,
                                            schema.data.decode('utf-8', errors='replace'))
                          if schema else MessageDefinition('', 'unknown', ''))
            try:
                profiles = parse_qos_profiles(channel.metadata.get(CHANNEL_QOS_KEY, ''))
            except BagFormatError:
                profiles = []
            writer.add_topic(channel.topic, definition.type_name, definition, profiles,
                             channel.metadata.get(CHANNEL_TYPE_HASH_KEY, ''))

        def take(record) -> None:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                add_channel(record)
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    return  # a message without its channel cannot be typed
                writer.write(channel.topic, record.data, record.log_time, record.publish_time,
                             record.sequence)

        try:
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    break
                if isinstance(record, Chunk):
                    contents = breakup_chunk(record, validate_crc=True)  # raises if damaged
                    for inner in contents:
                        take(inner)
                    report.chunks += 1
                    report.bytes_used = stream.tell()
                elif isinstance(record, (DataEnd, Footer)):
                    report.complete = True
                    report.bytes_used = stream.tell()
                    break
                else:
                    take(record)
                    report.bytes_used = stream.tell()
        except Exception as exc:  # noqa: BLE001 - any damage ends the salvage at that point
            if isinstance(exc, (EndOfFile, struct.error)):
                why = 'the file ends inside the next record (it was being written)'
            else:
                why = f'{type(exc).__name__}: {exc}'
            report.stopped = f'kept bytes 0-{report.bytes_used} of {report.bytes_total}; {why}'
        summary = writer.close()
    report.counts = {t.name: t.message_count for t in summary.topics}
    return report

