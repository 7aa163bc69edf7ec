"""/reference (trajectory_msgs/MultiDOFJointTrajectory): its bytes and its reader."""
from __future__ import annotations

import functools

from ..conventions import ODOM_FRAME, Reference, reference_fields, reference_from_fields

from .cdr import NS, CodecError, _CdrReader, _Marks, _put_stamp, _Template
from .stamps import stamp_ns, stamp_seconds

REFERENCE_JOINT = 'reference'


@functools.cache
def _reference():
    """The template (bytes, the offsets and Structs of the stamp, the pose, the velocity, the
    acceleration and the progress) and the reader of the generator's layout."""
    from geometry_msgs.msg import Transform, Twist
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
    marks, msg = _Marks(), MultiDOFJointTrajectory()
    msg.header.frame_id, msg.joint_names = ODOM_FRAME, [REFERENCE_JOINT]
    stamp = msg.header.stamp.sec, msg.header.stamp.nanosec = marks.stamp()
    point = MultiDOFJointTrajectoryPoint()
    transform, velocity, acceleration = Transform(), Twist(), Twist()
    translation, rotation = transform.translation, transform.rotation
    pose = (translation.x, translation.y, translation.z,
            rotation.x, rotation.y, rotation.z, rotation.w) = marks.doubles(7)
    twists = []
    for twist in (velocity, acceleration):
        lin, ang = twist.linear, twist.angular
        twists.append(marks.doubles(6))
        lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = twists[-1]
    progress = point.time_from_start.sec, point.time_from_start.nanosec = marks.stamp()
    point.transforms, point.velocities, point.accelerations = [transform], [velocity], [acceleration]
    msg.points = [point]
    t = _Template(msg)
    at = t.stamp(stamp), t.doubles(pose), t.doubles(twists[0]), t.doubles(twists[1]), t.stamp(progress)
    stamp_at, pose_at, velocity_at, acceleration_at, progress_at = at
    read = t.reader(stamp_at, pose_at[0], velocity_at[0], acceleration_at[0], progress_at)
    return (t.buf, *at, read)


_last_reference: tuple = (None, False, None)  # as _last_odom


def reference_bytes(ns: int, progress_ns: int, ref: Reference) -> bytes:
    """The CDR bytes of :func:`encode_reference`'s message (what the generator publishes)."""
    x, y, qx, qy, qz, qw, vx, vy, yaw_rate, ax, ay, yaw_accel = reference_fields(ref)
    template, stamp, (pose_at, pose), (vel_at, vel), (acc_at, acc), progress, _ = _reference()
    buf = template.copy()
    _put_stamp(buf, stamp, ns)
    _put_stamp(buf, progress, progress_ns)
    pose.pack_into(buf, pose_at, x, y, 0.0, qx, qy, qz, qw)
    vel.pack_into(buf, vel_at, vx, vy, 0.0, 0.0, 0.0, yaw_rate)
    acc.pack_into(buf, acc_at, ax, ay, 0.0, 0.0, 0.0, yaw_accel)
    return bytes(buf)


def decode_reference(msg, finished: bool = False) -> Reference:
    """The :class:`Reference` of one /reference (its first point), given typed or as CDR bytes;
    ``progress`` is the point's ``time_from_start``. ``finished`` is not in the message (it needs
    the trajectory's duration from /reference_path); no controller or guard reads it."""
    if isinstance(msg, bytes):
        global _last_reference
        last = _last_reference
        if msg is last[0] and finished == last[1]:
            return last[2]
        reference = _reference_from_cdr(msg, finished)
        _last_reference = (msg, finished, reference)
        return reference
    point = msg.points[0]
    pose, vel, acc = point.transforms[0], point.velocities[0], point.accelerations[0]
    t, r = pose.translation, pose.rotation
    return reference_from_fields(stamp_seconds(msg.header.stamp),
                                 stamp_seconds(point.time_from_start), finished,
                                 t.x, t.y, r.x, r.y, r.z, r.w, vel.linear.x, vel.linear.y,
                                 vel.angular.z, acc.linear.x, acc.linear.y, acc.angular.z)


def _reference_cdr(data: bytes):
    """(stamp [ns], first transform's 7 numbers, first velocity's 6, first acceleration's 6,
    progress [ns]) of a /reference's first point read from its CDR bytes; an empty sequence gives
    None in its place. CodecError without a point."""
    numbers = _reference()[6](data)
    if numbers is not None:  # the generator's layout
        return ((numbers[0] * NS + numbers[1]), numbers[2:9], numbers[9:15], numbers[15:21],
                numbers[21] * NS + numbers[22])
    r = _CdrReader(data, 'trajectory_msgs/MultiDOFJointTrajectory')
    sec = r.int32()
    ns = sec * NS + r.uint32()
    r.skip_string()  # header.frame_id
    for _ in range(r.uint32()):  # joint_names
        r.skip_string()
    if r.uint32() < 1:  # points
        raise CodecError('points', '/reference without a point')
    firsts = []
    for size in (7, 6, 6):  # transforms, velocities, accelerations
        count = r.uint32()
        firsts.append(r.doubles(size) if count else None)
        r.doubles(size * (count - 1) if count else 0)
    tsec = r.int32()
    return (ns, *firsts, tsec * NS + r.uint32())


def _reference_from_cdr(data: bytes, finished: bool) -> Reference:
    ns, pose, vel, acc, progress_ns = _reference_cdr(data)
    if pose is None:
        raise CodecError('points', '/reference without a transform')
    if vel is None or acc is None:
        raise CodecError('points', '/reference without a velocity and an acceleration')
    x, y, _, qx, qy, qz, qw = pose
    vx, vy, _, _, _, yaw_rate = vel
    ax, ay, _, _, _, yaw_accel = acc
    return reference_from_fields(ns * 1e-9, progress_ns * 1e-9, finished, x, y, qx, qy, qz, qw,
                                 vx, vy, yaw_rate, ax, ay, yaw_accel)


def reference_progress_ns(msg) -> int:
    """The progress [ns] a /reference carries (its point's ``time_from_start``), given typed or as
    CDR bytes; CodecError if it has no point."""
    if isinstance(msg, bytes):
        return _reference_cdr(msg)[4]
    if not msg.points:
        raise CodecError('points', '/reference without a point')
    return stamp_ns(msg.points[0].time_from_start)
