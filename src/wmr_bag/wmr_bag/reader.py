"""Reading rosbag2 MCAP bags (the recorder's, or rosbag2's own).

* :func:`iter_raw` yields ``(topic, type, log_time_ns, data)`` -- the serialized CDR bytes as
  recorded -- from a bag directory or an ``.mcap`` file, without ROS;
* :func:`iter_messages` yields the same with ``data`` deserialized into the ROS message class
  (needs rclpy and the message packages, imported only when called);
* :func:`topics`, :func:`message_counts` and :func:`read_metadata` describe a bag.

A file without a summary (a killed recorder) is refused, naming the salvage command
(:mod:`wmr_bag.recovery`). Bad input raises :class:`wmr_bag.errors.BagReadError`.
"""
from __future__ import annotations

import glob
import importlib
import os
from typing import Any, Iterable, Iterator, NamedTuple, Optional

import yaml

from .definitions import parse_type_name
from .errors import BagReadError, DefinitionNotFoundError
from .metadata import METADATA_FILE

SALVAGE_COMMAND = 'python -m wmr_bag.recovery'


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


MCAP_MAGIC = b'\x89MCAP0\r\n'


def _open_reader(path: str):
    from mcap.reader import make_reader
    file_path = mcap_path(path)
    try:
        stream = open(file_path, 'rb')
    except OSError as exc:
        raise BagReadError(f"cannot open '{file_path}': {exc.strerror}") from None
    if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:  # salvage advice only for an MCAP file
        stream.close()
        raise BagReadError(f"'{file_path}' is not an MCAP file (it does not start with the MCAP "
                           'magic bytes)')
    stream.seek(0)
    try:
        reader = make_reader(stream)
        summary = reader.get_summary()
    except Exception as exc:  # noqa: BLE001 - any mcap parse failure is a bad file
        stream.close()
        raise BagReadError(
            f"'{file_path}' is not a finalized MCAP file ({type(exc).__name__}: {exc}); if its "
            f'recorder was killed, salvage it with: {SALVAGE_COMMAND} {file_path} NEW_BAG_DIR'
        ) from None
    if summary is None:
        stream.close()
        raise BagReadError(f"'{file_path}' has no summary section; salvage it with: "
                           f'{SALVAGE_COMMAND} {file_path} NEW_BAG_DIR')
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
        except Exception as exc:  # noqa: BLE001 - any error of the reader: a damaged bag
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


def deserialize(raw: RawMessage) -> Any:
    """The ROS message of one :class:`RawMessage` (``rclpy.serialization``; needs rclpy and the
    message package)."""
    from rclpy.serialization import deserialize_message
    return deserialize_message(raw.data, message_class(raw.type))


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
