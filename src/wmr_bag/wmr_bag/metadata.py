"""``metadata.yaml``: the ``rosbag2_bagfile_information`` (version 9) of a bag directory.

The same mapping, without its top-level key, is the ``serialized_metadata`` of the MCAP file's
``rosbag2`` metadata record. The layout follows rosbag2_storage's ``yaml.hpp``; the text is
written with PyYAML (yaml-cpp, rosbag2's reader, and rosbags read any YAML layout of it).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import yaml

from .qos import QosProfile

METADATA_VERSION = 9
STORAGE_IDENTIFIER = 'mcap'
METADATA_FILE = 'metadata.yaml'
SERIALIZATION_FORMAT = 'cdr'
DEFAULT_ROS_DISTRO = 'jazzy'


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
    return yaml.safe_dump({'rosbag2_bagfile_information': metadata_node(summary)}, sort_keys=False)


def render_serialized_metadata(summary: BagSummary) -> str:
    """The ``serialized_metadata`` value of the MCAP ``rosbag2`` metadata record."""
    return yaml.safe_dump(metadata_node(summary), sort_keys=False)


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
