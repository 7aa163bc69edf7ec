"""Numeric conventions shared by the nodes and the offline runner (no rclpy).

The nodes exchange float64 message fields; the offline runner passes the same numbers through the
same functions here, so both see bit-identical inputs and a lockstep run of the graph gives the
same numbers as the offline run of the same scenario (docs/architecture.md, "Time: lockstep and
real time").

Frames (REP 103/105): ``odom`` is the world frame, ``base_link`` sits at the axle midpoint P_o,
x forward. Yaw is the heading phi.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

RIGHT_WHEEL_JOINT = 'right_wheel_joint'
LEFT_WHEEL_JOINT = 'left_wheel_joint'
WHEEL_JOINTS = (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT)
ODOM_FRAME = 'odom'
BASE_FRAME = 'base_link'


def format_duration(seconds: float) -> str:
    """A wall-time duration as the progress lines print it: '42 s', '3 min 05 s'."""
    seconds = max(0, round(seconds))
    return f'{seconds // 60} min {seconds % 60:02d} s' if seconds >= 60 else f'{seconds} s'


def wrap_angle(angle: float) -> float:
    """``angle`` mapped into [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` about z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about z, in (-pi, pi]) of a quaternion (x, y, z, w)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@dataclass(frozen=True)
class Measurement:
    """What a controller or the supervisor knows of the robot at one step: the content of
    ``/odom`` (pose of P_o in ``odom``, twist in ``base_link``).

    x, y [m]: P_o; yaw [rad] in (-pi, pi]; v [m/s]: forward speed of P_o; omega [rad/s].
    """

    stamp: float
    x: float
    y: float
    yaw: float
    v: float
    omega: float

    @classmethod
    def from_odom_fields(cls, stamp: float, x: float, y: float, qx: float, qy: float, qz: float,
                         qw: float, v: float, omega: float) -> 'Measurement':
        return cls(stamp, x, y, quaternion_to_yaw(qx, qy, qz, qw), v, omega)

    @classmethod
    def as_received(cls, stamp: float, fields) -> 'Measurement':
        """The measurement a node reads from /odom carrying ``fields`` (see
        ``wmr_dynamics_sim.model.odom_fields``)."""
        return cls.from_odom_fields(stamp, *fields)

    def centre_of_mass(self, d: float) -> tuple[float, float]:
        """P_c = P_o + d (cos phi, sin phi)."""
        return self.x + d * math.cos(self.yaw), self.y + d * math.sin(self.yaw)


@dataclass(frozen=True)
class Sample:
    """A trajectory at one progress value, in ``odom``: what the reference is, apart from when.

    x, y [m]: position of the reference point for P_c; vx, vy [m/s]: velocity; ax, ay [m/s^2]:
    acceleration (time derivatives along the progress); yaw [rad, in (-pi, pi]]: heading of the
    path tangent; yaw_rate [rad/s], yaw_accel [rad/s^2]: its first and second time derivatives
    (zero on straight segments; the jump at a corner is not represented in them).
    """

    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    yaw_rate: float
    ax: float
    ay: float
    yaw_accel: float

    @classmethod
    def at_rest(cls, x: float, y: float, yaw: float) -> 'Sample':
        """The pose (x, y, yaw) with velocity, acceleration and heading rates zero."""
        return cls(x, y, yaw, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, kw_only=True)
class Reference(Sample):
    """One reference sample, the content of ``/reference``: the :class:`Sample` fields, the step's
    ``stamp`` [s] and the reference progress ``progress`` (trajectory time in s, which stops while
    the reference is held). ``finished`` is true once the progress has reached the end of the
    trajectory. The sample's fields are positional, the other three keywords.
    """

    stamp: float
    progress: float
    finished: bool = False

    @classmethod
    def from_sample(cls, sample: Sample, *, stamp: float, progress: float,
                    finished: bool = False) -> 'Reference':
        """The reference at ``stamp`` and ``progress`` whose kinematics are ``sample``'s."""
        return cls(sample.x, sample.y, sample.yaw, sample.vx, sample.vy, sample.yaw_rate,
                   sample.ax, sample.ay, sample.yaw_accel, stamp=stamp, progress=progress,
                   finished=finished)


def reference_fields(ref: Reference) -> tuple:
    """The float64 fields of ``/reference`` for ``ref``, in the order of :func:`reference_from_fields`:
    (x, y, qx, qy, qz, qw, vx, vy, yaw_rate, ax, ay, yaw_accel)."""
    qx, qy, qz, qw = yaw_to_quaternion(ref.yaw)
    return ref.x, ref.y, qx, qy, qz, qw, ref.vx, ref.vy, ref.yaw_rate, ref.ax, ref.ay, ref.yaw_accel


def reference_from_fields(stamp: float, progress: float, finished: bool, x: float, y: float,
                          qx: float, qy: float, qz: float, qw: float, vx: float, vy: float,
                          yaw_rate: float, ax: float, ay: float, yaw_accel: float) -> Reference:
    """The :class:`Reference` a node reads from ``/reference`` (inverse of :func:`reference_fields`)."""
    return Reference(x, y, quaternion_to_yaw(qx, qy, qz, qw), vx, vy, yaw_rate, ax, ay, yaw_accel,
                     stamp=stamp, progress=progress, finished=finished)


def as_received(ref: Reference) -> Reference:
    """``ref`` after the round trip through ``/reference`` (the yaw passes through a quaternion).
    The offline runner applies it so that its controllers see what the nodes' controllers see."""
    return reference_from_fields(ref.stamp, ref.progress, ref.finished, *reference_fields(ref))
