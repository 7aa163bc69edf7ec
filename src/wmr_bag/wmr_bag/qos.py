"""QoS profiles as rosbag2 records them, and the subscription QoS a recorder asks for.

A channel's ``offered_qos_profiles`` (and, in metadata.yaml version 9, each topic's list) holds one
profile per publisher, policies by name, durations in seconds and nanoseconds, as rosbag2_storage's
``qos.cpp`` writes them.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import yaml

from .errors import BagFormatError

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
    """The channel metadata ``offered_qos_profiles``: the profiles as a YAML block sequence (``[]``
    when there are none), without a final newline -- the text rosbag2 writes."""
    return yaml.safe_dump([p.to_node() for p in profiles], sort_keys=False).rstrip('\n')


def parse_qos_profiles(value: Any) -> list[QosProfile]:
    """Profiles from a channel's ``offered_qos_profiles`` string or a metadata.yaml list."""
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
