"""/reference_path (nav_msgs/Path) and /reference_events (diagnostic_msgs/DiagnosticArray)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Path

from ..conventions import (ODOM_FRAME)

from .cdr import CodecError, HARDWARE_ID
from .stamps import set_stamp, stamp_seconds


@dataclass(frozen=True)
class PathInfo:
    """What /reference_path tells: the path's points (x, y), each one's progress [s], the goal
    (the last pose) and the trajectory's duration (the last pose's stamp) [s]."""

    points: tuple[tuple[float, float], ...]
    progress: tuple[float, ...]
    goal: tuple[float, float]
    duration: float


def decode_path(msg: Path) -> PathInfo:
    """The :class:`PathInfo` of a /reference_path; CodecError if it has no pose."""
    if not msg.poses:
        raise CodecError('poses', '/reference_path without a pose')
    points = tuple((p.pose.position.x, p.pose.position.y) for p in msg.poses)
    progress = tuple(stamp_seconds(p.header.stamp) for p in msg.poses)
    return PathInfo(points, progress, points[-1], progress[-1])


def event_status(kind: str, message: str, values: Mapping[str, Any]) -> DiagnosticStatus:
    """One event of /reference_events: ``name`` = the kind (``corner``, ``hold``, ``release``,
    ``end``), values written with ``repr`` (strings as they are)."""
    return DiagnosticStatus(
        level=DiagnosticStatus.OK, name=kind, message=message, hardware_id=HARDWARE_ID,
        values=[KeyValue(key=k, value=v if isinstance(v, str) else repr(v))
                for k, v in values.items()])


def encode_events(ns: int, statuses) -> DiagnosticArray:
    """/reference_events at ``ns`` carrying ``statuses`` (:func:`event_status`)."""
    msg = DiagnosticArray()
    msg.header.frame_id = ODOM_FRAME
    set_stamp(msg.header.stamp, ns)
    msg.status = list(statuses)
    return msg


def _event_value(text: str):
    if text == 'none':
        return None
    try:
        return float(text)
    except ValueError:
        return text


def decode_events(msg: DiagnosticArray) -> list[tuple[str, dict[str, Any]]]:
    """The events of one /reference_events: (kind, {key: value}) with numbers as floats and
    ``none`` as None, in order."""
    return [(status.name, {kv.key: _event_value(kv.value) for kv in status.values})
            for status in msg.status]
