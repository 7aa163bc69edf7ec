"""One encoder and one decoder for every message the graph carries (message types, no rclpy).

The nodes publish through the ``encode_*`` functions and read through the ``decode_*`` functions;
the bag analysis reads the recorded messages through the same decoders and the tests build their
hand-made messages with the same encoders. The offline runner passes its numbers through the
conversions these functions use (``Measurement.as_received``, ``conventions.as_received``), so a
lockstep graph and an offline run see bit-identical numbers (docs/architecture.md).

An encoder fills ``msg`` when one is given (a node reuses its message objects from step to step)
and returns it; otherwise it makes a new message.

Stamps are matched as integer nanoseconds (:func:`stamp_ns`) and seen by the cores as float
seconds ``ns * 1e-9`` (:func:`stamp_seconds`), the number the offline runner computes for step k
(``k * period_ns * 1e-9``; ``sec + nanosec * 1e-9`` differs from it in the last bit for about
40 % of the stamps).
"""
from __future__ import annotations

import math
import operator
import struct
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Transform, Twist
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from .conventions import (BASE_FRAME, ODOM_FRAME, RIGHT_WHEEL_JOINT,
                          WHEEL_JOINTS, Measurement, Reference, reference_fields,
                          reference_from_fields)

NS = 1_000_000_000
REFERENCE_JOINT = 'reference'
HARDWARE_ID = 'wmr'
SUPERVISOR_STATUS = 'supervisor'
HANDOVER_STATUS = 'handover'


class CodecError(ValueError):
    """A message does not carry what its topic's contract says (``reason`` names the defect)."""

    def __init__(self, reason: str, detail: str):
        self.reason = reason
        self.detail = detail
        super().__init__(f'{reason}: {detail}')


# --- CDR, for the messages a node reads or writes as bytes ------------------------------------------
# XCDR1 as rmw_fastrtps writes it: a 4-byte encapsulation header (0x00 0x01: little endian; 0x00 0x00:
# big), then the fields, each aligned to its size counted from the end of that header; a string is
# a uint32 length that counts a final NUL, the bytes, the NUL; a sequence a uint32 count, the items.
_CDR_LE = b'\x00\x01\x00\x00'


class _CdrReader:
    def __init__(self, data: bytes, what: str):
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise CodecError('cdr', f'not a CDR {what} ({len(data)} bytes)')
        self.data, self.pos, self.what = data, 4, what
        little = data[1] == 1
        self.u32 = (_U32 if little else _U32_BE).unpack_from
        self.i32 = (_I32 if little else _I32_BE).unpack_from
        self.little = little

    def _at(self, size: int) -> int:
        pos = self.pos + (-(self.pos - 4)) % size
        if pos + size > len(self.data):
            raise CodecError('cdr', f'truncated CDR {self.what}')
        self.pos = pos + size
        return pos

    def uint32(self) -> int:
        return self.u32(self.data, self._at(4))[0]

    def int32(self) -> int:
        return self.i32(self.data, self._at(4))[0]

    def byte(self) -> int:
        return self.data[self._at(1)]

    def doubles(self, n: int) -> tuple[float, ...]:
        """``n`` consecutive float64 (an array, or fields that follow each other)."""
        if n == 0:
            return ()
        pos = self._at(8)
        self.pos = pos + 8 * n
        if self.pos > len(self.data):
            raise CodecError('cdr', f'truncated CDR {self.what}')
        return struct.unpack_from(('<' if self.little else '>') + 'd' * n, self.data, pos)

    def skip_string(self) -> None:
        n = self.uint32()
        self.pos += n

    def string(self) -> str:
        n = self.uint32()
        if n < 1 or self.pos + n > len(self.data):
            raise CodecError('cdr', f'bad string in CDR {self.what}')
        start, self.pos = self.pos, self.pos + n
        return self.data[start:start + n - 1].decode('utf-8', errors='replace')


_NULS = (b'\x00', b'\x00' * 2, b'\x00' * 3, b'\x00' * 4)  # a string's NUL and padding
_STRINGS: dict[str, bytes] = {}  # texts written often (keys, modes, flags) -> their CDR
_STRINGS_KEPT = 4096


def _cdr_string(text: str) -> bytes:
    """A CDR string at a 4-aligned offset: its length (counting the NUL), the bytes, the NUL and
    the padding that aligns the next field to 4."""
    data = _STRINGS.get(text)
    if data is None:
        encoded = text.encode('utf-8')
        n = len(encoded) + 1
        data = _U32.pack(n) + encoded + _NULS[(-n) % 4]
        if len(_STRINGS) < _STRINGS_KEPT:
            _STRINGS[text] = data
    return data


_U32, _I32 = struct.Struct('<I'), struct.Struct('<i')
_U32_BE, _I32_BE = struct.Struct('>I'), struct.Struct('>i')
_STAMP = struct.Struct('<iI')
_ONE = _U32.pack(1)


class _Template:
    """The CDR bytes of a message whose strings and sequence lengths never change, with the offsets
    of its stamps and numbers: each message is a copy of the template with those written in. This
    is what a node publishes on a per-step topic: rclpy's conversion of a typed message walks
    every nested field in Python (an Odometry's two 36-element covariance arrays included) and
    cost a third of the trajectory generator's wall time."""

    def __init__(self):
        self.buf = bytearray(_CDR_LE)
        self.numbers: dict[int, tuple[str, int]] = {}  # offset -> struct codes, their count

    def _align(self, size: int) -> int:
        self.buf += bytes((-(len(self.buf) - 4)) % size)
        return len(self.buf)

    def stamp(self) -> int:
        """A builtin_interfaces/Time or Duration; its offset."""
        offset = self._align(4)
        self.buf += bytes(8)
        self.numbers[offset] = ('iI', 2)
        return offset

    def uint32(self, value: int) -> None:
        self._align(4)
        self.buf += _U32.pack(value)

    def string(self, text: str) -> None:
        data = text.encode('utf-8')
        self.uint32(len(data) + 1)
        self.buf += data + b'\x00'

    def strings(self, texts: Sequence[str]) -> None:
        self.uint32(len(texts))
        for text in texts:
            self.string(text)

    def doubles(self, n: int) -> tuple[int, struct.Struct]:
        """``n`` float64, zero in the template; their offset and the Struct that writes them."""
        offset = self._align(8) if n else len(self.buf)
        self.buf += bytes(8 * n)
        if n:
            self.numbers[offset] = (f'{n}d', n)
        return offset, struct.Struct(f'<{n}d')

    def reader(self, *offsets: int) -> '_Layout':
        """Reads the numbers at ``offsets`` (those of :meth:`stamp` and :meth:`doubles`) from a
        message laid out as this template."""
        return _Layout(bytes(self.buf), self.numbers, offsets)

    def sequence(self, n: int) -> tuple[int, struct.Struct]:
        """A sequence of ``n`` float64 (its count, then the numbers)."""
        self.uint32(n)
        return self.doubles(n)


class _Layout:
    """The numbers of a message laid out exactly as a template -- the messages the graph's own
    nodes publish -- read in one unpack: the bytes between the numbers (the encapsulation, the
    strings, the sequence counts, the padding) must equal the template's. Any other layout (a
    longer frame_id, big-endian CDR, a third joint) reads as None, for the general reader."""

    def __init__(self, template: bytes, numbers: Mapping[int, tuple[str, int]],
                 wanted: Sequence[int]):
        codes, consts, picked, pos, index = ['<'], [], [], 0, 0
        for offset in sorted(numbers):
            code, count = numbers[offset]
            if offset > pos:
                codes.append(f'{offset - pos}s')
                consts.append(index)
                index += 1
            codes.append(code)
            if offset in wanted:
                picked.append((wanted.index(offset), range(index, index + count)))
            index += count
            pos = offset + struct.calcsize('<' + code)
        if len(template) > pos:
            codes.append(f'{len(template) - pos}s')
            consts.append(index)
        assert len(consts) >= 2 and len(picked) == len(wanted)  # itemgetter returns tuples
        self.size = len(template)
        self.unpack = struct.Struct(''.join(codes)).unpack
        self.consts = operator.itemgetter(*consts)
        self.const_values = self.consts(self.unpack(template))
        self.picked = operator.itemgetter(*[i for _, indices in sorted(picked) for i in indices])

    def __call__(self, data: bytes) -> tuple | None:
        if len(data) != self.size:
            return None
        values = self.unpack(data)
        if self.consts(values) != self.const_values:
            return None
        return self.picked(values)


def _put_stamp(buf: bytearray, offset: int, ns: int) -> None:
    sec, nanosec = divmod(ns, NS)
    _STAMP.pack_into(buf, offset, sec, nanosec)


# --- stamps ----------------------------------------------------------------------------------------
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


def time_of(ns: int) -> Time:
    """A new builtin_interfaces/Time of ``ns`` nanoseconds."""
    return set_stamp(Time(), ns)


# --- /clock ----------------------------------------------------------------------------------------
_CLOCK = _Template()
_CLOCK_STAMP = _CLOCK.stamp()


def clock_bytes(ns: int) -> bytes:
    """The CDR bytes of the rosgraph_msgs/Clock of ``ns``."""
    buf = _CLOCK.buf.copy()
    _put_stamp(buf, _CLOCK_STAMP, ns)
    return bytes(buf)


# --- /odom -----------------------------------------------------------------------------------------
def encode_odom(ns: int, fields, msg: Odometry | None = None) -> Odometry:
    """/odom at ``ns`` for the plant's ``fields`` (x, y, qx, qy, qz, qw, v, omega:
    ``wmr_dynamics_sim.model.odom_fields``): pose of P_o in ``odom``, twist in ``base_link``."""
    if msg is None:
        msg = Odometry()
        msg.header.frame_id = ODOM_FRAME
        msg.child_frame_id = BASE_FRAME
    x, y, qx, qy, qz, qw, v, omega = fields
    set_stamp(msg.header.stamp, ns)
    pose = msg.pose.pose
    pose.position.x, pose.position.y = x, y
    q = pose.orientation
    q.x, q.y, q.z, q.w = qx, qy, qz, qw
    msg.twist.twist.linear.x = v
    msg.twist.twist.angular.z = omega
    return msg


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


# --- /reference ------------------------------------------------------------------------------------
def new_reference_message() -> MultiDOFJointTrajectory:
    """An empty /reference: frame ``odom``, joint ``reference``, one point with one transform,
    velocity and acceleration."""
    msg = MultiDOFJointTrajectory()
    msg.header.frame_id = ODOM_FRAME
    msg.joint_names = [REFERENCE_JOINT]
    point = MultiDOFJointTrajectoryPoint()
    point.transforms = [Transform()]
    point.velocities = [Twist()]
    point.accelerations = [Twist()]
    point.time_from_start = Duration()
    msg.points = [point]
    return msg


def encode_reference(ns: int, progress_ns: int, ref: Reference,
                     msg: MultiDOFJointTrajectory | None = None) -> MultiDOFJointTrajectory:
    """/reference at ``ns``: the point's transform is the reference pose of P_c (yaw = path
    heading), its velocity (linear x, y; angular z = heading rate) and acceleration, and
    ``time_from_start`` the progress ``progress_ns``."""
    if msg is None:
        msg = new_reference_message()
    x, y, qx, qy, qz, qw, vx, vy, yaw_rate, ax, ay, yaw_accel = reference_fields(ref)
    set_stamp(msg.header.stamp, ns)
    point = msg.points[0]
    tr = point.transforms[0]
    tr.translation.x, tr.translation.y = x, y
    r = tr.rotation
    r.x, r.y, r.z, r.w = qx, qy, qz, qw
    vel, acc = point.velocities[0], point.accelerations[0]
    vel.linear.x, vel.linear.y, vel.angular.z = vx, vy, yaw_rate
    acc.linear.x, acc.linear.y, acc.angular.z = ax, ay, yaw_accel
    set_stamp(point.time_from_start, progress_ns)
    return msg


def _reference_template():
    t = _Template()
    stamp = t.stamp()
    t.string(ODOM_FRAME)
    t.strings([REFERENCE_JOINT])
    t.uint32(1)  # points
    t.uint32(1)  # transforms
    pose = t.doubles(7)
    t.uint32(1)  # velocities
    velocity = t.doubles(6)
    t.uint32(1)  # accelerations
    acceleration = t.doubles(6)
    progress = t.stamp()  # time_from_start
    read = t.reader(stamp, pose[0], velocity[0], acceleration[0], progress)
    return t.buf, stamp, pose, velocity, acceleration, progress, read


(_REFERENCE, _REF_STAMP, _REF_POSE, _REF_VEL, _REF_ACC, _REF_PROGRESS,
 _REF_READ) = _reference_template()
_last_reference: tuple = (None, False, None)  # as _last_odom


def reference_bytes(ns: int, progress_ns: int, ref: Reference) -> bytes:
    """The CDR bytes of :func:`encode_reference`'s message (what the generator publishes)."""
    x, y, qx, qy, qz, qw, vx, vy, yaw_rate, ax, ay, yaw_accel = reference_fields(ref)
    buf = _REFERENCE.copy()
    _put_stamp(buf, _REF_STAMP, ns)
    _put_stamp(buf, _REF_PROGRESS, progress_ns)
    _REF_POSE[1].pack_into(buf, _REF_POSE[0], x, y, 0.0, qx, qy, qz, qw)
    _REF_VEL[1].pack_into(buf, _REF_VEL[0], vx, vy, 0.0, 0.0, 0.0, yaw_rate)
    _REF_ACC[1].pack_into(buf, _REF_ACC[0], ax, ay, 0.0, 0.0, 0.0, yaw_accel)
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
    numbers = _REF_READ(data)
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


# --- /wheel_states and /wheel_torque_cmd -----------------------------------------------------------
@dataclass(frozen=True)
class WheelPair:
    """A value per wheel, right first, whatever the order of the message's joints."""

    right: float
    left: float


def _wheel_order(names) -> tuple[int, int]:
    """Indices of the right and left wheel in a message naming exactly the two joints."""
    if len(names) != 2 or set(names) != set(WHEEL_JOINTS):
        raise CodecError('joints', f'joints {list(names)}')
    return (0, 1) if names[0] == RIGHT_WHEEL_JOINT else (1, 0)


def encode_wheel_states(ns: int, angles, rates, efforts, msg: JointState | None = None) -> JointState:
    """/wheel_states at ``ns``: per joint (right, left) the angle [rad], the rate [rad/s] and the
    torque applied over the period that ended at ``ns`` [N m]."""
    if msg is None:
        msg = JointState()
        msg.name = list(WHEEL_JOINTS)
    set_stamp(msg.header.stamp, ns)
    msg.position = [float(angles[0]), float(angles[1])]
    msg.velocity = [float(rates[0]), float(rates[1])]
    msg.effort = [float(efforts[0]), float(efforts[1])]
    return msg


class _JointState:
    """The fields of a sensor_msgs/JointState read from its CDR bytes (stamp, names, arrays)."""

    __slots__ = ('ns', 'name', 'position', 'velocity', 'effort')

    def __init__(self, data: bytes):
        r = _CdrReader(data, 'sensor_msgs/JointState')
        sec = r.int32()
        self.ns = sec * NS + r.uint32()
        r.skip_string()  # header.frame_id
        self.name = [r.string() for _ in range(r.uint32())]
        self.position, self.velocity, self.effort = (r.doubles(r.uint32()) for _ in range(3))


def _joint_state(msg) -> tuple[int, Sequence[str], Sequence[float], Sequence[float]]:
    """(stamp [ns], names, rates, efforts) of a JointState given typed or as CDR bytes."""
    if isinstance(msg, bytes):
        js = _JointState(msg)
        return js.ns, js.name, js.velocity, js.effort
    return stamp_ns(msg.header.stamp), msg.name, msg.velocity, msg.effort


def decode_wheel_angles(msg) -> tuple[int, WheelPair]:
    """(stamp [ns], wheel angles [rad]) of one /wheel_states, given typed or as CDR bytes;
    CodecError unless it names the two joints with two positions."""
    if isinstance(msg, bytes):
        js = _JointState(msg)
        ns, names, position = js.ns, js.name, js.position
    else:
        ns, names, position = stamp_ns(msg.header.stamp), msg.name, msg.position
    r, left = _wheel_order(names)
    if len(position) != 2:
        raise CodecError('position', f'{len(position)} positions')
    return ns, WheelPair(position[r], position[left])


def _joint_template(n_position: int, n_velocity: int, n_effort: int):
    t = _Template()
    stamp = t.stamp()
    t.string('')  # header.frame_id
    t.strings(WHEEL_JOINTS)
    return t.buf, stamp, t.sequence(n_position), t.sequence(n_velocity), t.sequence(n_effort), t


_WHEELS, _WHEELS_STAMP, _WHEELS_ANGLE, _WHEELS_RATE, _WHEELS_EFFORT, _t = _joint_template(2, 2, 2)
_WHEELS_READ = _t.reader(_WHEELS_STAMP, _WHEELS_RATE[0], _WHEELS_EFFORT[0])
_COMMAND, _COMMAND_STAMP, _, _, _COMMAND_EFFORT, _t = _joint_template(0, 0, 2)
_COMMAND_READ = _t.reader(_COMMAND_STAMP, _COMMAND_EFFORT[0])
del _t
_RIGHT, _LEFT = (0, 1) if WHEEL_JOINTS[0] == RIGHT_WHEEL_JOINT else (1, 0)  # in the templates


def wheel_states_bytes(ns: int, angles, rates, efforts) -> bytes:
    """The CDR bytes of :func:`encode_wheel_states`'s message (what the plant publishes)."""
    buf = _WHEELS.copy()
    _put_stamp(buf, _WHEELS_STAMP, ns)
    for (offset, pack), pair in ((_WHEELS_ANGLE, angles), (_WHEELS_RATE, rates),
                                 (_WHEELS_EFFORT, efforts)):
        pack.pack_into(buf, offset, float(pair[0]), float(pair[1]))
    return bytes(buf)


def torque_command_bytes(ns: int, tau_r: float, tau_l: float) -> bytes:
    """The CDR bytes of :func:`encode_torque_command`'s message (what a controller publishes)."""
    buf = _COMMAND.copy()
    _put_stamp(buf, _COMMAND_STAMP, ns)
    offset, pack = _COMMAND_EFFORT
    pack.pack_into(buf, offset, float(tau_r), float(tau_l))
    return bytes(buf)


def decode_wheel_states(msg) -> tuple[WheelPair, WheelPair]:
    """(rates [rad/s], applied torques [N m]) of one /wheel_states, given typed or as CDR bytes;
    CodecError unless it names the two joints with two rates and two efforts."""
    numbers = _WHEELS_READ(msg) if isinstance(msg, bytes) else None
    if numbers is not None:  # the plant's layout: ns, rates, efforts
        rate, effort = numbers[2:4], numbers[4:6]
        return (WheelPair(rate[_RIGHT], rate[_LEFT]), WheelPair(effort[_RIGHT], effort[_LEFT]))
    _, names, rate, effort = _joint_state(msg)
    r, left = _wheel_order(names)
    if len(rate) != 2 or len(effort) != 2:
        raise CodecError('effort', f'{len(rate)} rates and {len(effort)} efforts')
    return WheelPair(rate[r], rate[left]), WheelPair(effort[r], effort[left])


def encode_torque_command(ns: int, tau_r: float, tau_l: float,
                          msg: JointState | None = None) -> JointState:
    """/wheel_torque_cmd answering the step stamped ``ns``: effort = [tau_r, tau_l] N m."""
    if msg is None:
        msg = JointState()
        msg.name = list(WHEEL_JOINTS)
    set_stamp(msg.header.stamp, ns)
    msg.effort = [float(tau_r), float(tau_l)]
    return msg


def decode_torque_command(msg) -> tuple[int, float, float]:
    """(stamp [ns], tau_r, tau_l) of a /wheel_torque_cmd, given typed or as CDR bytes. CodecError,
    with ``reason`` one of ``joints`` (not exactly the two wheel joints), ``effort`` (not two
    efforts) or ``not_finite``, for a command that must not be integrated."""
    numbers = _COMMAND_READ(msg) if isinstance(msg, bytes) else None
    if numbers is not None:  # a controller's layout: ns, efforts
        ns, effort = numbers[0] * NS + numbers[1], numbers[2:4]
        tau_r, tau_l = effort[_RIGHT], effort[_LEFT]
    else:
        ns, names, _, effort = _joint_state(msg)
        r, left = _wheel_order(names)
        if len(effort) != 2:
            raise CodecError('effort', f'{len(effort)} efforts')
        tau_r, tau_l = effort[r], effort[left]
    if not (math.isfinite(tau_r) and math.isfinite(tau_l)):
        raise CodecError('not_finite', f'effort {list(effort)}')
    return ns, float(tau_r), float(tau_l)


# --- /supervisor/state -----------------------------------------------------------------------------
def _text(value: float) -> str:
    return repr(float(value))  # repr reads back exactly


def _flag(value: bool) -> str:
    return 'true' if value else 'false'


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


@dataclass
class SupervisorState:
    """The content of one /supervisor/state (docs/architecture.md).

    ``mode`` was active at the stamp (its controller commanded this step), ``next_mode`` is active
    from the next step; ``next_controller`` is the controller enabled for the next step, the one
    this state hands it to (``'none'`` if none). ``lyapunov`` holds V per mode, ``signals`` every
    other guard signal. ``transition`` is the record of the transition decided at this step
    (``TransitionRecord.as_dict`` keys), ``fault`` the fault reason in the fault mode.
    """

    stamp_ns: int
    mode: str
    controller: str
    next_mode: str
    next_controller: str
    reference_held: bool
    lyapunov: dict[str, float] = field(default_factory=dict)
    signals: dict[str, float] = field(default_factory=dict)
    transition: dict[str, Any] | None = None
    fault: str | None = None


def _state_pairs(state: SupervisorState) -> list[tuple[str, str]]:
    pairs = [('mode', state.mode), ('controller', state.controller),
             ('next_mode', state.next_mode), ('next_controller', state.next_controller),
             ('reference_held', _flag(state.reference_held))]
    pairs += [(f'V.{mode}', _text(v)) for mode, v in state.lyapunov.items()]
    pairs += [(f'signal.{name}', _text(v)) for name, v in state.signals.items()]
    record = state.transition
    if record is not None:
        prev = record['v_prev_end']
        pairs += [('transition.edge', record['edge']), ('transition.source', record['source']),
                  ('transition.target', record['target']),
                  ('transition.guard', '; '.join(record['guard'])),
                  ('mlf.v_end', _text(record['v_end'])),
                  ('mlf.v_prev_end', 'none' if prev is None else _text(prev)),
                  ('mlf.held', _flag(record['mlf_held']))]
    return pairs


def _state_message(state: SupervisorState) -> str:
    return f'fault: {state.fault}' if state.fault is not None else state.mode


def encode_supervisor_state(state: SupervisorState) -> bytes:
    """/supervisor/state serialised (CDR, what ``publish`` sends for a DiagnosticArray): one
    DiagnosticStatus named ``supervisor``, hardware_id ``wmr``; level OK, or ERROR in the fault
    mode; message the mode (or ``fault: <reason>``); the key/values of the contract in order,
    floats written with ``repr``. Built as bytes: the supervisor publishes it every step, and the
    twenty-odd KeyValue messages are the cost of the typed path (:func:`supervisor_state_message`
    builds the same message typed; a test checks the two serialise alike)."""
    level = _level(DiagnosticStatus.ERROR if state.fault is not None else DiagnosticStatus.OK)
    pairs = _state_pairs(state)
    parts = [_CDR_LE, _STAMP.pack(*divmod(state.stamp_ns, NS)), _cdr_string(''),  # frame_id
             _ONE, bytes((level, 0, 0, 0)), _cdr_string(SUPERVISOR_STATUS),
             _cdr_string(_state_message(state)), _cdr_string(HARDWARE_ID), _U32.pack(len(pairs))]
    for key, value in pairs:
        parts.append(_cdr_string(key))
        parts.append(_cdr_string(value))
    data = b''.join(parts)
    if pairs:  # no padding after the last field: the last string's part less its length and text
        last = parts[-1]
        data = data[:len(data) - (len(last) - 4 - _U32.unpack_from(last)[0])]
    return data


def supervisor_state_message(state: SupervisorState) -> DiagnosticArray:
    """The same /supervisor/state as a typed DiagnosticArray (for hand-made messages)."""
    status = DiagnosticStatus()
    status.level = DiagnosticStatus.ERROR if state.fault is not None else DiagnosticStatus.OK
    status.name = SUPERVISOR_STATUS
    status.hardware_id = HARDWARE_ID
    status.message = _state_message(state)
    status.values = [KeyValue(key=key, value=value) for key, value in _state_pairs(state)]
    msg = DiagnosticArray()
    set_stamp(msg.header.stamp, state.stamp_ns)
    msg.status = [status]
    return msg


def _level(level) -> int:
    """A DiagnosticStatus level (a byte, or an int from some deserialisers) as an int."""
    return level[0] if isinstance(level, (bytes, bytearray)) else int(level)


def _statuses(msg) -> tuple[int, list[tuple[int, str, str, list[tuple[str, str]]]]]:
    """(stamp [ns], [(level, name, message, [(key, value)])]) of a DiagnosticArray, given typed or
    as CDR bytes (a raw subscription's)."""
    if isinstance(msg, (bytes, bytearray, memoryview)):
        reader = _CdrReader(bytes(msg), 'diagnostic_msgs/DiagnosticArray')
        sec = reader.int32()
        ns = sec * NS + reader.uint32()
        reader.string()  # frame_id
        statuses = []
        for _ in range(reader.uint32()):
            level = reader.byte()
            name, message = reader.string(), reader.string()
            reader.string()  # hardware_id
            statuses.append((level, name, message,
                             [(reader.string(), reader.string()) for _ in range(reader.uint32())]))
        return ns, statuses
    return stamp_ns(msg.header.stamp), [
        (_level(st.level), st.name, st.message, [(kv.key, kv.value) for kv in st.values])
        for st in msg.status]


def supervisor_status(msg):
    """(stamp [ns], level, message, [(key, value)]) of the ``supervisor`` status of a
    /supervisor/state (typed or CDR bytes), or None if it has none."""
    ns, statuses = _statuses(msg)
    for level, name, message, pairs in statuses:
        if name == SUPERVISOR_STATUS:
            return ns, level, message, pairs
    return None


def decode_supervisor_state(msg) -> SupervisorState | None:
    """The :class:`SupervisorState` of one /supervisor/state (typed or CDR bytes), or None if it
    has no ``supervisor`` status. A missing key reads as empty (``''``), an unreadable number as
    NaN."""
    found = supervisor_status(msg)
    if found is None:
        return None
    ns, level, message, pairs = found
    values = dict(pairs)
    lyapunov = {key[2:]: _number(v) for key, v in values.items() if key.startswith('V.')}
    signals = {key[7:]: _number(v) for key, v in values.items() if key.startswith('signal.')}
    transition = None
    if values.get('transition.edge'):
        prev = values.get('mlf.v_prev_end', 'none')
        transition = {
            'stamp': ns * 1e-9, 'source': values.get('transition.source', ''),
            'target': values.get('transition.target', ''), 'edge': values['transition.edge'],
            'guard': [g for g in values.get('transition.guard', '').split('; ') if g],
            'v_end': _number(values.get('mlf.v_end', 'nan')),
            'v_prev_end': None if prev == 'none' else _number(prev),
            'mlf_held': values.get('mlf.held') == 'true'}
    fault = None
    if level >= _level(DiagnosticStatus.ERROR):
        fault = message[len('fault: '):] if message.startswith('fault: ') else message
    return SupervisorState(
        stamp_ns=ns, mode=values.get('mode', ''),
        controller=values.get('controller', ''), next_mode=values.get('next_mode', ''),
        next_controller=values.get('next_controller', ''),
        reference_held=values.get('reference_held') == 'true', lyapunov=lyapunov,
        signals=signals, transition=transition, fault=fault)


def encode_handover(ns: int, next_mode: str, next_controller: str) -> DiagnosticArray:
    """/supervisor/handover: the hand-over decided at step ``ns`` (stamp t_k): from step k + 1 on,
    ``next_controller`` commands (``'none'``: no controller), in mode ``next_mode``. One
    DiagnosticStatus named ``handover``, hardware_id ``wmr``, level OK, message the controller,
    key/values ``next_mode`` and ``next_controller``. Published when the controller changes (and
    once at start-up), so typed: it is not on the per-step path."""
    status = DiagnosticStatus()
    status.level = DiagnosticStatus.OK
    status.name = HANDOVER_STATUS
    status.hardware_id = HARDWARE_ID
    status.message = next_controller
    status.values = [KeyValue(key='next_mode', value=next_mode),
                     KeyValue(key='next_controller', value=next_controller)]
    msg = DiagnosticArray()
    set_stamp(msg.header.stamp, ns)
    msg.status = [status]
    return msg


def decode_handover(msg) -> tuple[int, str] | None:
    """(stamp [ns], next_controller) of a /supervisor/handover (typed or CDR bytes), or None if it
    has no ``handover`` status naming a controller."""
    ns, statuses = _statuses(msg)
    for _, name, _, pairs in statuses:
        if name == HANDOVER_STATUS:
            controller = dict(pairs).get('next_controller')
            return None if not controller else (ns, controller)
    return None


# --- /graph_events ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class NodeGone:
    """One node of a process that exited, as ``/graph_events`` reports it."""

    node: str
    process: str
    exit_status: int      # as a shell gives it: 128 + N when ended by signal N
    what: str             # e.g. ``exited with status 137 (killed by SIGKILL)``
    loop: bool            # a node of the control loop (plant, generator, controller, supervisor)


def encode_graph_events(wall_ns: int, gone: Sequence[NodeGone]) -> DiagnosticArray:
    """/graph_events: every node whose process has exited during the run so far (the newest message
    holds them all). header.stamp = the wall time (system clock) of the newest exit seen; one
    DiagnosticStatus per node: name = the node, hardware_id ``wmr``, level ERROR, message = what
    happened to its process; key/values ``event`` (``exited``), ``process``, ``exit_status``,
    ``role`` (``loop`` or ``listener``). Published by the bring-up when a process exits, latched."""
    msg = DiagnosticArray()
    set_stamp(msg.header.stamp, wall_ns)
    for g in gone:
        status = DiagnosticStatus()
        status.level = DiagnosticStatus.ERROR
        status.name = g.node
        status.hardware_id = HARDWARE_ID
        status.message = g.what
        status.values = [KeyValue(key='event', value='exited'),
                         KeyValue(key='process', value=g.process),
                         KeyValue(key='exit_status', value=str(g.exit_status)),
                         KeyValue(key='role', value='loop' if g.loop else 'listener')]
        msg.status.append(status)
    return msg


def decode_graph_events(msg) -> list[NodeGone]:
    """The nodes a /graph_events message (typed or CDR bytes) reports gone; statuses without
    ``event: exited`` are ignored."""
    out = []
    for _, name, message, pairs in _statuses(msg)[1]:
        values = dict(pairs)
        if values.get('event') != 'exited':
            continue
        try:
            status = int(values.get('exit_status', ''))
        except ValueError:
            status = -1
        out.append(NodeGone(name, values.get('process', name), status, message,
                            values.get('role') == 'loop'))
    return out


# --- /reference_path and /reference_events ---------------------------------------------------------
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
