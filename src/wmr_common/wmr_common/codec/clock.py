"""/clock (rosgraph_msgs/Clock) as bytes."""
from __future__ import annotations

import functools

from .cdr import _Marks, _Template, _put_stamp


@functools.cache
def _clock():
    from rosgraph_msgs.msg import Clock
    marks, msg = _Marks(), Clock()
    stamp = msg.clock.sec, msg.clock.nanosec = marks.stamp()
    t = _Template(msg)
    return t.buf, t.stamp(stamp)


def clock_bytes(ns: int) -> bytes:
    """The CDR bytes of the rosgraph_msgs/Clock of ``ns``."""
    template, stamp = _clock()
    buf = template.copy()
    _put_stamp(buf, stamp, ns)
    return bytes(buf)
