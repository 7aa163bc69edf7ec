"""The bag layout that rosbag2 (ROS 2 Jazzy, storage plugin ``mcap``) writes, without rclpy.

A bag is a directory ``<name>/`` holding

* ``<name>_0.mcap``: MCAP with profile ``ros2``; one schema per message type, named
  ``pkg/msg/Type``, in ``ros2msg`` encoding (the full definition text, see
  :func:`message_definition`); one channel per topic in ``cdr`` encoding whose metadata holds
  ``offered_qos_profiles`` (:func:`render_qos_profiles`) and ``topic_type_hash``; messages as the
  serialized CDR bytes received; a metadata record ``rosbag2`` holding ``serialized_metadata``;
  chunked and compressed, with message indexes, chunk indexes and statistics in the summary;
* ``metadata.yaml``: ``rosbag2_bagfile_information``, version 9 (:func:`render_metadata_yaml`).

The formats follow rosbag2's sources: ``rosbag2_cpp`` ``local_message_definition_source.cpp``
(definition text), ``rosbag2_storage`` ``qos.cpp`` and ``yaml.hpp`` (QoS and metadata YAML, as
yaml-cpp emits them) and ``rosbag2_storage_mcap`` ``mcap_storage.cpp`` (schemas, channels, the
``rosbag2`` metadata record). ``docs/recording.md`` describes the result.

:class:`BagWriter` writes such a bag. Every chunk goes to the operating system as soon as it is
complete, so a process killed without warning leaves the chunks already closed readable
(``wmr_analysis.bag_reader.recover`` salvages them).
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence

# -- names and constants of the layout ------------------------------------------------------------

PROFILE = 'ros2'
MESSAGE_ENCODING = 'cdr'
SERIALIZATION_FORMAT = 'cdr'
METADATA_VERSION = 9
STORAGE_IDENTIFIER = 'mcap'
METADATA_FILE = 'metadata.yaml'
MCAP_METADATA_NAME = 'rosbag2'            # MCAP metadata record written on close
MCAP_METADATA_KEY = 'serialized_metadata'
CHANNEL_QOS_KEY = 'offered_qos_profiles'
CHANNEL_TYPE_HASH_KEY = 'topic_type_hash'
DEFAULT_ROS_DISTRO = 'jazzy'
SEPARATOR = '=' * 80                      # line between two definitions in a schema
COMPRESSIONS = ('zstd', 'lz4', 'none')
MAX_DEFINITION_DEPTH = 50                 # rosbag2's limit on nested definitions


class BagFormatError(ValueError):
    """A bag cannot be written as asked (bad path, bad option, unknown topic)."""


class DefinitionNotFoundError(LookupError):
    """No definition file exists for a type."""


# -- message definitions ---------------------------------------------------------------------------

# Field types in a .msg ("foo_msgs/Bar" in "foo_msgs/Bar[] bar"), as rosbag2 matches them.
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+', re.ASCII)
# Included types in an .idl ("foo_msgs/msg/Bar" in #include "foo_msgs/msg/Bar.idl").
_IDL_INCLUDE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)', re.ASCII)
PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string'})
_ROS_NAME = '[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_2 = re.compile(f'({_ROS_NAME})/({_ROS_NAME})')
_TYPE_3 = re.compile(f'({_ROS_NAME})/({_ROS_NAME})/({_ROS_NAME})')

# lookup(package, interface folder, type, extension) -> the file's text, or None if it is absent.
Lookup = Callable[[str, str, str, str], Optional[str]]


@dataclass(frozen=True)
class MessageDefinition:
    """The schema of one message type: ``encoding`` is ``ros2msg``, ``ros2idl`` or ``unknown``
    (no definition found; ``text`` is then empty)."""

    type_name: str
    encoding: str
    text: str


def parse_type_name(type_name: str) -> tuple[str, str, str]:
    """``(package, interface folder, type)`` of ``pkg/Type`` (folder ``msg``) or ``pkg/msg/Type``.

    Raises DefinitionNotFoundError for any other form.
    """
    match = _TYPE_2.fullmatch(type_name)
    if match:
        return match.group(1), 'msg', match.group(2)
    match = _TYPE_3.fullmatch(type_name)
    if match:
        return match.group(1), match.group(2), match.group(3)
    raise DefinitionNotFoundError(f'not a ROS interface type name: {type_name!r}')


def msg_dependencies(text: str, package: str) -> list[str]:
    """The non-primitive field types of a ``.msg`` text, sorted, as ``pkg/Type``; a type without a
    package is taken from ``package``."""
    found = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in PRIMITIVE_TYPES:
            continue
        found.add(name if '/' in name else f'{package}/{name}')
    return sorted(found)


def idl_dependencies(text: str) -> list[str]:
    """The types an ``.idl`` text includes, sorted, as ``pkg/msg/Type``."""
    return sorted({match.group(1) for match in _IDL_INCLUDE.finditer(text)})


def delimiter(type_name: str, fmt: str) -> str:
    """The two lines that introduce a dependency: 80 ``=`` then ``MSG: type`` (or ``IDL:``)."""
    return f"{SEPARATOR}\n{'MSG' if fmt == 'msg' else 'IDL'}: {type_name}\n"


def message_definition(type_name: str, lookup: Lookup) -> MessageDefinition:
    """The full definition text of ``type_name`` as rosbag2 stores it in an MCAP schema.

    The type's own ``.msg`` text comes first; then, depth first in sorted order, each dependency
    not yet written, as ``"\\n" + 80 '=' + "\\nMSG: pkg/Type\\n" + its text (and its own
    dependencies)``. When a ``.msg`` is missing anywhere in the tree, the whole definition is made
    of ``.idl`` files instead (encoding ``ros2idl``, every part introduced by ``IDL: pkg/msg/Type``).
    Without either, the encoding is ``unknown`` and the text empty.
    """
    try:
        return MessageDefinition(type_name, 'ros2msg', _full_text(type_name, 'msg', lookup))
    except DefinitionNotFoundError:
        pass
    try:
        text = delimiter(type_name, 'idl') + _full_text(type_name, 'idl', lookup)
        return MessageDefinition(type_name, 'ros2idl', text)
    except DefinitionNotFoundError:
        return MessageDefinition(type_name, 'unknown', '')


def _full_text(root: str, fmt: str, lookup: Lookup) -> str:
    seen: set[str] = set()
    cache: dict[str, tuple[str, list[str]]] = {}

    def spec(name: str) -> tuple[str, list[str]]:
        if name not in cache:
            package, folder, base = parse_type_name(name)
            text = lookup(package, folder, base, '.' + fmt)
            if text is None:
                raise DefinitionNotFoundError(f'no .{fmt} definition for {name}')
            deps = msg_dependencies(text, package) if fmt == 'msg' else idl_dependencies(text)
            cache[name] = (text, deps)
        return cache[name]

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise DefinitionNotFoundError(f'definition of {root} nests deeper than {MAX_DEFINITION_DEPTH}')
        text, deps = spec(name)
        out = [text]
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                out.append('\n' + delimiter(dep, fmt) + append(dep, depth - 1))
        return ''.join(out)

    return append(root, MAX_DEFINITION_DEPTH)


def share_lookup(share_directory: Callable[[str], Optional[str]]) -> Lookup:
    """A :data:`Lookup` reading ``<share>/<folder>/<Type><ext>``, where ``share_directory(pkg)``
    gives a package's share directory (or None if the package is unknown)."""
    def lookup(package: str, folder: str, base: str, ext: str) -> Optional[str]:
        share = share_directory(package)
        if share is None:
            return None
        path = os.path.join(share, folder, base + ext)
        try:
            with open(path, encoding='utf-8', newline='') as stream:
                return stream.read()
        except OSError:
            return None
    return lookup


# -- QoS profiles ---------------------------------------------------------------------------------

# rmw enum values -> the strings of rmw_qos_*_policy_to_str (metadata version 9).
HISTORY_NAMES = {0: 'system_default', 1: 'keep_last', 2: 'keep_all'}
RELIABILITY_NAMES = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 4: 'best_available'}
DURABILITY_NAMES = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 4: 'best_available'}
LIVELINESS_NAMES = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 5: 'best_available'}
_POLICIES = {'history': HISTORY_NAMES, 'reliability': RELIABILITY_NAMES,
             'durability': DURABILITY_NAMES, 'liveliness': LIVELINESS_NAMES}
_NS = 1_000_000_000


@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile as rosbag2 records it: policies by name (``unknown`` where the
    middleware does not say), durations in nanoseconds."""

    history: str
    depth: int
    reliability: str
    durability: str
    deadline_ns: int
    lifespan_ns: int
    liveliness: str
    liveliness_lease_duration_ns: int
    avoid_ros_namespace_conventions: bool

    @classmethod
    def from_policy_values(cls, history: int, depth: int, reliability: int, durability: int,
                           deadline_ns: int, lifespan_ns: int, liveliness: int,
                           liveliness_lease_duration_ns: int,
                           avoid_ros_namespace_conventions: bool) -> 'QosProfile':
        """From the rmw enum values (rclpy's ``QoS*Policy`` values)."""
        return cls(HISTORY_NAMES.get(int(history), 'unknown'), int(depth),
                   RELIABILITY_NAMES.get(int(reliability), 'unknown'),
                   DURABILITY_NAMES.get(int(durability), 'unknown'), int(deadline_ns),
                   int(lifespan_ns), LIVELINESS_NAMES.get(int(liveliness), 'unknown'),
                   int(liveliness_lease_duration_ns), bool(avoid_ros_namespace_conventions))

    def to_node(self) -> dict[str, Any]:
        """The YAML mapping, keys in rosbag2's order."""
        return {
            'history': self.history,
            'depth': self.depth,
            'reliability': self.reliability,
            'durability': self.durability,
            'deadline': _duration_node(self.deadline_ns),
            'lifespan': _duration_node(self.lifespan_ns),
            'liveliness': self.liveliness,
            'liveliness_lease_duration': _duration_node(self.liveliness_lease_duration_ns),
            'avoid_ros_namespace_conventions': self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_node(cls, node: Mapping[str, Any]) -> 'QosProfile':
        """From a YAML mapping, with policies given by name (version 9) or number (version 8)."""
        def policy(key: str) -> str:
            value = node[key]
            if isinstance(value, bool) or not isinstance(value, (int, str)):
                raise BagFormatError(f'QoS policy {key}: {value!r} is not a name or a number')
            if isinstance(value, int):
                return _POLICIES[key].get(value, 'unknown')
            return value

        def duration(key: str) -> int:
            return int(node[key]['sec']) * _NS + int(node[key]['nsec'])

        try:
            return cls(policy('history'), int(node['depth']), policy('reliability'),
                       policy('durability'), duration('deadline'), duration('lifespan'),
                       policy('liveliness'), duration('liveliness_lease_duration'),
                       bool(node['avoid_ros_namespace_conventions']))
        except (KeyError, TypeError, ValueError) as exc:
            raise BagFormatError(f'not a QoS profile: {dict(node)!r} ({exc})') from None


def _duration_node(ns: int) -> dict[str, int]:
    return {'sec': ns // _NS, 'nsec': ns % _NS}


def render_qos_profiles(profiles: Sequence[QosProfile]) -> str:
    """The channel metadata ``offered_qos_profiles``: the profiles as a YAML sequence, as
    ``YAML::Dump`` writes it (``[]`` when there are none, no final newline)."""
    return emit_yaml([p.to_node() for p in profiles])


def parse_qos_profiles(value: Any) -> list[QosProfile]:
    """Profiles from a channel's ``offered_qos_profiles`` string or a metadata.yaml list."""
    import yaml
    if isinstance(value, str):
        if not value.strip():
            return []
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise BagFormatError(f'offered_qos_profiles is not YAML: {exc}') from None
    if value is None:
        return []
    if not isinstance(value, list):
        raise BagFormatError(f'offered_qos_profiles is not a list: {value!r}')
    return [QosProfile.from_node(item) for item in value]


# -- YAML in yaml-cpp's block style -------------------------------------------------------------

_PLAIN = re.compile(r'[A-Za-z0-9_/][A-Za-z0-9_/.\-]*\Z')
_RESERVED = frozenset(
    '~ null Null NULL true True TRUE false False FALSE yes Yes YES no No NO on On ON off Off OFF '
    'y Y n N'.split())


def _scalar(value: Any) -> str:
    if value is None:
        return '~'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        if _PLAIN.match(value) and value not in _RESERVED and not _numeric(value):
            return value
        return _double_quoted(value)
    if isinstance(value, list) and not value:
        return '[]'
    if isinstance(value, dict) and not value:
        return '{}'
    raise TypeError(f'cannot write {type(value).__name__} as YAML')


def _double_quoted(text: str) -> str:
    out = []
    for char in text:
        code = ord(char)
        if char in '"\\':
            out.append('\\' + char)
        elif 0x20 <= code < 0x7f:
            out.append(char)
        elif code < 0x10000:
            out.append(f'\\u{code:04x}')
        else:
            out.append(f'\\U{code:08x}')
    return '"' + ''.join(out) + '"'


def _numeric(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        pass
    try:
        int(text, 0)
        return True
    except ValueError:
        return False


def _emit_map(node: Mapping[str, Any], indent: int) -> list[str]:
    lines = []
    pad = ' ' * indent
    for name, value in node.items():
        key = _scalar(str(name))
        if isinstance(value, dict) and value:
            lines.append(f'{pad}{key}:')
            lines += _emit_map(value, indent + 2)
        elif isinstance(value, list) and value:
            lines.append(f'{pad}{key}:')
            lines += _emit_seq(value, indent + 2)
        else:
            lines.append(f'{pad}{key}: {_scalar(value)}')
    return lines


def _emit_seq(items: Sequence[Any], indent: int) -> list[str]:
    lines = []
    pad = ' ' * indent
    for item in items:
        if isinstance(item, dict) and item:
            sub = _emit_map(item, indent + 2)
            sub[0] = f'{pad}- {sub[0].lstrip()}'
            lines += sub
        elif isinstance(item, (dict, list)) and item:
            raise TypeError('nested sequences are not part of the bag format')
        else:
            lines.append(f'{pad}- {_scalar(item)}')
    return lines


def emit_yaml(node: Any) -> str:
    """``node`` (mappings, sequences, str, int, bool, None) as yaml-cpp's emitter writes it: block
    style, two-space indents, a sequence indented under its key, no final newline."""
    if isinstance(node, dict) and node:
        return '\n'.join(_emit_map(node, 0))
    if isinstance(node, list) and node:
        return '\n'.join(_emit_seq(node, 0))
    return _scalar(node)


# -- metadata.yaml ----------------------------------------------------------------------------------

@dataclass
class TopicRecord:
    """One topic of a bag: what ``topics_with_message_count`` says of it."""

    name: str
    type: str
    offered_qos_profiles: tuple[QosProfile, ...] = ()
    type_description_hash: str = ''
    serialization_format: str = SERIALIZATION_FORMAT
    message_count: int = 0


@dataclass
class BagSummary:
    """What metadata.yaml describes: the file, its topics and the span of the log times."""

    file_name: str
    topics: list[TopicRecord]
    starting_time_ns: int
    duration_ns: int
    ros_distro: str = DEFAULT_ROS_DISTRO
    custom_data: dict[str, str] = field(default_factory=dict)

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics)


def metadata_node(summary: BagSummary) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping (version 9), keys in rosbag2's order. MCAP chunk
    compression is internal to the file, so ``compression_format`` and ``compression_mode`` (file or
    message compression by rosbag2_compression) are empty."""
    starting = {'nanoseconds_since_epoch': summary.starting_time_ns}
    duration = {'nanoseconds': summary.duration_ns}
    return {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_IDENTIFIER,
        'duration': duration,
        'starting_time': starting,
        'message_count': summary.message_count,
        'topics_with_message_count': [
            {'topic_metadata': {
                'name': t.name,
                'type': t.type,
                'serialization_format': t.serialization_format,
                'offered_qos_profiles': [p.to_node() for p in t.offered_qos_profiles],
                'type_description_hash': t.type_description_hash,
            }, 'message_count': t.message_count}
            for t in summary.topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [summary.file_name],
        'files': [{'path': summary.file_name, 'starting_time': dict(starting),
                   'duration': dict(duration), 'message_count': summary.message_count}],
        'custom_data': dict(summary.custom_data) or None,
        'ros_distro': summary.ros_distro,
    }


def render_metadata_yaml(summary: BagSummary) -> str:
    """The text of ``metadata.yaml``."""
    return emit_yaml({'rosbag2_bagfile_information': metadata_node(summary)})


def render_serialized_metadata(summary: BagSummary) -> str:
    """The ``serialized_metadata`` value of the MCAP ``rosbag2`` metadata record."""
    return emit_yaml(metadata_node(summary))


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


def write_metadata_file(bag_dir: str, summary: BagSummary) -> str:
    """Write ``metadata.yaml`` into ``bag_dir`` (through a temporary file, then renamed)."""
    path = os.path.join(bag_dir, METADATA_FILE)
    tmp = path + '.tmp'
    with open(tmp, 'w', encoding='utf-8') as stream:
        stream.write(render_metadata_yaml(summary))
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(tmp, path)
    return path


# -- the MCAP writer ----------------------------------------------------------------------------------

def _library() -> str:
    try:
        from importlib.metadata import version
        return f'wmr_analysis recorder, mcap-python {version("mcap")}'
    except Exception:  # noqa: BLE001 - the library string is informative only
        return 'wmr_analysis recorder, mcap-python'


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
        self._writer = Writer(self._sink, chunk_size=chunk_size, compression=kind)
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

    def close(self) -> BagSummary:
        """Finish the MCAP (last chunk, ``rosbag2`` metadata record, summary, indexes, statistics,
        footer) and write ``metadata.yaml``. Calling it again does nothing."""
        summary = self.summary()
        if self._closed:
            return summary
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


# -- the subscription a recorder asks for ---------------------------------------------------------

@dataclass(frozen=True)
class RequestedQos:
    """The QoS a recorder subscribes with to receive from every publisher of a topic."""

    reliable: bool
    transient_local: bool
    depth: int
    warnings: tuple[str, ...] = ()


def adapt_request_to_offers(topic: str, offers: Sequence[QosProfile],
                            min_depth: int = 1000) -> RequestedQos:
    """rosbag2's rule (``Rosbag2QoS::adapt_request_to_offers``): reliable only if every publisher
    is reliable, transient local only if every publisher is transient local (so that a late
    subscription still receives the history they keep), otherwise the policy that connects to all.
    The history is ``KEEP_LAST`` with a depth of at least ``min_depth`` and at least the deepest
    offer, so that a recorder that falls behind by that many messages loses none."""
    if not offers:
        return RequestedQos(True, False, min_depth)
    reliable = sum(p.reliability == 'reliable' for p in offers)
    transient = sum(p.durability == 'transient_local' for p in offers)
    warnings = []
    if 0 < reliable < len(offers):
        warnings.append(f"some, but not all, publishers on '{topic}' are reliable: subscribing "
                        'best effort to connect to all of them; messages from the reliable ones '
                        'may be dropped')
    if 0 < transient < len(offers):
        warnings.append(f"some, but not all, publishers on '{topic}' are transient local: "
                        'subscribing volatile to connect to all of them; messages they published '
                        'before the subscription are not received')
    depth = max([min_depth] + [p.depth for p in offers])
    return RequestedQos(reliable == len(offers), transient == len(offers), depth, tuple(warnings))
