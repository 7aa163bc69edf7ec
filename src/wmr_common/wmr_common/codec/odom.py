"""/odom (nav_msgs/Odometry): its bytes and its reader."""
from __future__ import annotations


from ..conventions import (BASE_FRAME, ODOM_FRAME, Measurement)

from .cdr import NS, _CdrReader, _Template, _put_stamp
from .stamps import stamp_seconds


def _odom_template():
    t = _Template()
    stamp = t.stamp()
    t.string(ODOM_FRAME)  # header.frame_id
    t.string(BASE_FRAME)  # child_frame_id
    pose = t.doubles(7)
    t.doubles(36)  # pose covariance: zero
    linear = t.doubles(1)  # twist.linear.x; linear y, z and angular x, y: zero
    t.doubles(4)
    angular_z = t.doubles(1)
    t.doubles(36)  # twist covariance: zero
    return t.buf, stamp, pose, linear, angular_z, t.reader(stamp, pose[0], linear[0], angular_z[0])


_ODOM, _ODOM_STAMP, _ODOM_POSE, _ODOM_V, _ODOM_OMEGA, _ODOM_READ = _odom_template()
# The newest message read and what it gave (bytes and the result are immutable): in the composed
# loop the supervisor and the active controller read the same /odom and /reference objects.
_last_odom: tuple = (None, None)


def odom_bytes(ns: int, fields) -> bytes:
    """The CDR bytes of :func:`encode_odom`'s message (what the plant publishes)."""
    x, y, qx, qy, qz, qw, v, omega = fields
    buf = _ODOM.copy()
    _put_stamp(buf, _ODOM_STAMP, ns)
    offset, pose = _ODOM_POSE
    pose.pack_into(buf, offset, x, y, 0.0, qx, qy, qz, qw)
    _ODOM_V[1].pack_into(buf, _ODOM_V[0], v)
    _ODOM_OMEGA[1].pack_into(buf, _ODOM_OMEGA[0], omega)
    return bytes(buf)


def decode_odom(msg) -> Measurement:
    """The :class:`Measurement` one /odom carries (pose of P_o, twist in base_link), given typed or
    as CDR bytes (read here without building the message: its two covariance arrays and nested
    messages are most of the cost of taking an Odometry)."""
    if isinstance(msg, bytes):
        global _last_odom
        last = _last_odom  # one read: a snapshot, whatever another thread does
        if msg is last[0]:  # the message another node of the process read this step
            return last[1]
        numbers = _ODOM_READ(msg)
        if numbers is not None:  # the plant's layout
            sec, nanosec, x, y, _, qx, qy, qz, qw, v, omega = numbers
            measurement = Measurement.from_odom_fields((sec * NS + nanosec) * 1e-9, x, y, qx, qy,
                                                       qz, qw, v, omega)
            _last_odom = (msg, measurement)
            return measurement
        r = _CdrReader(msg, 'nav_msgs/Odometry')
        sec = r.int32()
        ns = sec * NS + r.uint32()
        r.skip_string()  # header.frame_id
        r.skip_string()  # child_frame_id
        x, y, _, qx, qy, qz, qw = r.doubles(7)
        r.doubles(36)  # pose covariance
        v, _, _, _, _, omega = r.doubles(6)
        return Measurement.from_odom_fields(ns * 1e-9, x, y, qx, qy, qz, qw, v, omega)
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    twist = msg.twist.twist
    return Measurement.from_odom_fields(stamp_seconds(msg.header.stamp), p.x, p.y, q.x, q.y, q.z,
                                        q.w, twist.linear.x, twist.angular.z)
