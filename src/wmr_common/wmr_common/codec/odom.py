"""/odom (nav_msgs/Odometry): its bytes and its reader."""
from __future__ import annotations

import functools

from ..conventions import (BASE_FRAME, ODOM_FRAME, Measurement)

from .cdr import NS, _CdrReader, _Marks, _Template, _put_stamp
from .stamps import stamp_seconds


@functools.cache
def _odom():
    """The template (bytes, the offsets and Structs of the stamp, the pose, v and omega) and the
    reader of the plant's layout."""
    from nav_msgs.msg import Odometry
    marks, msg = _Marks(), Odometry()
    msg.header.frame_id, msg.child_frame_id = ODOM_FRAME, BASE_FRAME
    stamp = msg.header.stamp.sec, msg.header.stamp.nanosec = marks.stamp()
    position, orientation = msg.pose.pose.position, msg.pose.pose.orientation
    pose = (position.x, position.y, position.z,
            orientation.x, orientation.y, orientation.z, orientation.w) = marks.doubles(7)
    linear, angular_z = marks.doubles(1), marks.doubles(1)
    msg.twist.twist.linear.x = linear[0]
    msg.twist.twist.angular.z = angular_z[0]  # the covariances and the other twist fields: zero
    t = _Template(msg)
    stamp_at, pose_at, linear_at, angular_z_at = (t.stamp(stamp), t.doubles(pose),
                                                  t.doubles(linear), t.doubles(angular_z))
    return (t.buf, stamp_at, pose_at, linear_at, angular_z_at,
            t.reader(stamp_at, pose_at[0], linear_at[0], angular_z_at[0]))


# The newest message read and what it gave (bytes and the result are immutable): in the composed
# loop the supervisor and the active controller read the same /odom and /reference objects.
_last_odom: tuple = (None, None)


def odom_bytes(ns: int, fields) -> bytes:
    """The CDR bytes of :func:`encode_odom`'s message (what the plant publishes)."""
    x, y, qx, qy, qz, qw, v, omega = fields
    template, stamp, (pose_at, pose), (v_at, v_pack), (omega_at, omega_pack), _ = _odom()
    buf = template.copy()
    _put_stamp(buf, stamp, ns)
    pose.pack_into(buf, pose_at, x, y, 0.0, qx, qy, qz, qw)
    v_pack.pack_into(buf, v_at, v)
    omega_pack.pack_into(buf, omega_at, omega)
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
        numbers = _odom()[5](msg)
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
