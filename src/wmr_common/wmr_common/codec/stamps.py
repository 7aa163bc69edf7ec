"""Stamps: builtin_interfaces/Time as integer nanoseconds, and the time at the start of a
message serialised as CDR."""
from __future__ import annotations


from .cdr import NS, _CdrReader, _STAMP


def stamp_ns(stamp) -> int:
    """A builtin_interfaces/Time (or Duration) as integer nanoseconds: the key messages match by."""
    return stamp.sec * NS + stamp.nanosec


def stamp_seconds(stamp) -> float:
    """A builtin_interfaces/Time (or Duration) as the float seconds the cores see (``ns * 1e-9``)."""
    return (stamp.sec * NS + stamp.nanosec) * 1e-9


def set_stamp(stamp, ns: int):
    """Set a builtin_interfaces/Time (or Duration) to ``ns`` nanoseconds (>= 0); returns it."""
    stamp.sec, stamp.nanosec = divmod(int(ns), NS)
    return stamp


def leading_stamp_ns(data: bytes) -> int:
    """The time [ns] at the start of a message serialised as CDR (the bytes a raw subscription
    receives): a rosgraph_msgs/Clock's ``clock``, or the ``header.stamp`` of any message that begins
    with a std_msgs/Header (every per-step message of the graph)."""
    if data[:2] == b'\x00\x01' and len(data) >= 12:  # little endian, as the graph writes it
        sec, nanosec = _STAMP.unpack_from(data, 4)
        return sec * NS + nanosec
    reader = _CdrReader(data, 'message starting with a time')
    sec = reader.int32()
    return sec * NS + reader.uint32()


