"""/clock (rosgraph_msgs/Clock) as bytes."""
from __future__ import annotations

from .cdr import _Template, _put_stamp


_CLOCK = _Template()
_CLOCK_STAMP = _CLOCK.stamp()


def clock_bytes(ns: int) -> bytes:
    """The CDR bytes of the rosgraph_msgs/Clock of ``ns``."""
    buf = _CLOCK.buf.copy()
    _put_stamp(buf, _CLOCK_STAMP, ns)
    return bytes(buf)
