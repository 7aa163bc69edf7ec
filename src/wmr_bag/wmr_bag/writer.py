"""Writing a bag directory as rosbag2 (ROS 2 Jazzy, storage plugin ``mcap``) writes it, without
rclpy.

A bag is a directory ``<name>/`` holding

* ``<name>_0.mcap``: MCAP with profile ``ros2``; one schema per message type, named
  ``pkg/msg/Type``, in ``ros2msg`` encoding (the full definition text,
  :func:`wmr_bag.definitions.message_definition`); one channel per topic in ``cdr`` encoding whose
  metadata holds ``offered_qos_profiles`` (:func:`wmr_bag.qos.render_qos_profiles`) and
  ``topic_type_hash``; messages as the serialized CDR bytes received; a metadata record
  ``rosbag2`` holding ``serialized_metadata``; chunked and compressed, with message indexes, chunk
  indexes and statistics in the summary;
* ``metadata.yaml``: ``rosbag2_bagfile_information``, version 9 (:mod:`wmr_bag.metadata`).

The records follow rosbag2_storage_mcap's ``mcap_storage.cpp`` (schemas, channels, the
``rosbag2`` metadata record). ``docs/recording.md`` describes the result.

:class:`BagWriter` writes such a bag. Every chunk goes to the operating system as soon as it is
complete, so a process killed without warning leaves the chunks already closed readable
(:func:`wmr_bag.recovery.recover` salvages them).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Iterable, Optional

from .definitions import MessageDefinition
from .errors import BagFormatError
from .metadata import (DEFAULT_ROS_DISTRO, BagSummary, TopicRecord, render_serialized_metadata,
                       write_metadata_file)
from .qos import QosProfile, render_qos_profiles

PROFILE = 'ros2'
MESSAGE_ENCODING = 'cdr'
MCAP_METADATA_NAME = 'rosbag2'            # MCAP metadata record written on close
MCAP_METADATA_KEY = 'serialized_metadata'
CHANNEL_QOS_KEY = 'offered_qos_profiles'
CHANNEL_TYPE_HASH_KEY = 'topic_type_hash'
COMPRESSIONS = ('zstd', 'lz4', 'none')


def mcap_file_name(bag_dir: str) -> str:
    """``<name>_0.mcap`` for the bag directory ``.../<name>``."""
    name = os.path.basename(os.path.normpath(bag_dir))
    return f'{name}_0.mcap'


def check_new_bag_directory(bag_dir: str) -> str:
    """The absolute path of ``bag_dir`` if a bag may be created there: it must not exist, or be an
    empty directory. Raises BagFormatError saying why not."""
    if not bag_dir:
        raise BagFormatError('no bag directory given (empty string)')
    path = os.path.abspath(bag_dir)
    if os.path.basename(path) in ('', '.', '..'):
        raise BagFormatError(f"'{bag_dir}' does not name a directory to create")
    if os.path.lexists(path):
        if not os.path.isdir(path):
            raise BagFormatError(f"'{bag_dir}' exists and is not a directory")
        if os.listdir(path):
            raise BagFormatError(f"'{bag_dir}' already exists and is not empty; "
                                 'a bag is never written over another')
    return path


# -- the MCAP writer ----------------------------------------------------------------------------------

def _library() -> str:
    try:
        from importlib.metadata import version
        return f'wmr_bag recorder, mcap-python {version("mcap")}'
    except Exception:  # noqa: BLE001 - the library string is informative only
        return 'wmr_bag recorder, mcap-python'


class _DirectSink:
    """A file sink that hands every write to the operating system at once (no user-space
    buffer), so that what the MCAP writer has written survives the process being killed."""

    def __init__(self, path: str):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._position = 0

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
            self._position += written
        return len(data)

    def tell(self) -> int:
        return self._position

    def flush(self) -> None:
        pass

    def sync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


@dataclass
class _Topic:
    record: TopicRecord
    channel_id: int


class BagWriter:
    """Writes one bag directory (see the module docstring).

    Parameters
    ----------
    bag_dir : the directory to create; it must not exist or be empty (BagFormatError otherwise).
    compression : chunk compression, ``zstd``, ``lz4`` or ``none``.
    chunk_size : uncompressed chunk size in bytes at which a chunk is closed and written.
    ros_distro : the ``ros_distro`` written into the metadata.
    """

    def __init__(self, bag_dir: str, compression: str = 'zstd', chunk_size: int = 1024 * 1024,
                 ros_distro: str = DEFAULT_ROS_DISTRO):
        from mcap.writer import CompressionType, Writer

        if compression not in COMPRESSIONS:
            raise BagFormatError(f"compression must be one of {', '.join(COMPRESSIONS)} (got {compression!r})")
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size <= 0:
            raise BagFormatError(f'chunk_size must be a positive number of bytes (got {chunk_size!r})')
        self.path = check_new_bag_directory(bag_dir)
        os.makedirs(self.path, exist_ok=True)
        self.file_name = mcap_file_name(self.path)
        self.mcap_path = os.path.join(self.path, self.file_name)
        self.ros_distro = ros_distro
        self.compression = compression
        self._sink = _DirectSink(self.mcap_path)
        kind = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}[compression]
        self._writer = Writer(self._sink,  # type: ignore[arg-type]  # the writer needs only write() and tell()
                              chunk_size=chunk_size, compression=kind)
        self._writer.start(profile=PROFILE, library=_library())
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._first_ns: Optional[int] = None
        self._last_ns: Optional[int] = None
        self._closed = False

    # topics
    def has_topic(self, name: str) -> bool:
        return name in self._topics

    def add_topic(self, name: str, type_name: str, definition: MessageDefinition,
                  offered_qos_profiles: Iterable[QosProfile] = (),
                  type_description_hash: str = '') -> None:
        """Register a topic: its schema (once per type) and its channel."""
        if self._closed:
            raise BagFormatError('the bag is closed')
        if name in self._topics:
            raise BagFormatError(f"topic '{name}' is already in the bag")
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding=definition.encoding, data=definition.text.encode('utf-8'))
        profiles = tuple(offered_qos_profiles)
        channel_id = self._writer.register_channel(
            topic=name, message_encoding=MESSAGE_ENCODING, schema_id=self._schemas[type_name],
            metadata={CHANNEL_QOS_KEY: render_qos_profiles(profiles),
                      CHANNEL_TYPE_HASH_KEY: type_description_hash})
        self._topics[name] = _Topic(TopicRecord(name, type_name, profiles, type_description_hash),
                                    channel_id)

    # messages
    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int,
              sequence: int = 0) -> None:
        """Append one serialized message (bytes as received) to ``topic``."""
        entry = self._topics.get(topic)
        if entry is None:
            raise BagFormatError(f"topic '{topic}' was not added to the bag")
        if self._closed:
            raise BagFormatError('the bag is closed')
        self._writer.add_message(channel_id=entry.channel_id, log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns, sequence=sequence)
        entry.record.message_count += 1
        if self._first_ns is None or log_time_ns < self._first_ns:
            self._first_ns = log_time_ns
        if self._last_ns is None or log_time_ns > self._last_ns:
            self._last_ns = log_time_ns

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, by topic (every added topic, in the order added)."""
        return {name: t.record.message_count for name, t in self._topics.items()}

    @property
    def closed(self) -> bool:
        return self._closed

    def summary(self) -> BagSummary:
        first = self._first_ns if self._first_ns is not None else 0
        last = self._last_ns if self._last_ns is not None else first
        return BagSummary(self.file_name, [t.record for t in self._topics.values()], first,
                          last - first, self.ros_distro)

    def close(self, custom_data: Optional[dict[str, str]] = None) -> BagSummary:
        """Finish the MCAP (last chunk, ``rosbag2`` metadata record, summary, indexes, statistics,
        footer) and write ``metadata.yaml``, with ``custom_data`` (strings) in both. Calling it
        again does nothing."""
        summary = self.summary()
        if self._closed:
            return summary
        summary.custom_data = dict(custom_data or {})
        self._closed = True
        try:
            self._writer.flush()  # the last chunk first, then the rosbag2 record, then the summary
            self._writer.add_metadata(MCAP_METADATA_NAME,
                                      {MCAP_METADATA_KEY: render_serialized_metadata(summary)})
            self._writer.finish()
            self._sink.sync()
        finally:
            self._sink.close()
        write_metadata_file(self.path, summary)
        return summary

    def abandon(self) -> None:
        """Close the file without a summary (what remains is what a killed recorder leaves)."""
        self._closed = True
        self._sink.close()
