"""/wheel_states and /wheel_torque_cmd (sensor_msgs/JointState): their bytes and readers."""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Sequence

from ..conventions import RIGHT_WHEEL_JOINT, WHEEL_JOINTS

from .cdr import CodecError, NS, _CdrReader, _Marks, _Template, _put_stamp
from .stamps import stamp_ns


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
    from sensor_msgs.msg import JointState
    marks, msg = _Marks(), JointState()
    msg.name = list(WHEEL_JOINTS)  # header.frame_id: empty
    stamp = msg.header.stamp.sec, msg.header.stamp.nanosec = marks.stamp()
    position, velocity, effort = (marks.doubles(n) for n in (n_position, n_velocity, n_effort))
    msg.position, msg.velocity, msg.effort = position, velocity, effort
    t = _Template(msg)
    return t, t.stamp(stamp), t.doubles(position), t.doubles(velocity), t.doubles(effort)


@functools.cache
def _wheels():
    """/wheel_states as the plant writes it: the template, the offsets and Structs of the stamp,
    the angles, the rates and the efforts, and the reader of the stamp, the rates and the
    efforts."""
    t, stamp, angle, rate, effort = _joint_template(2, 2, 2)
    return t.buf, stamp, angle, rate, effort, t.reader(stamp, rate[0], effort[0])


@functools.cache
def _command():
    """/wheel_torque_cmd as a controller writes it: the template, the offset of the stamp, the
    offset and Struct of the efforts, and the reader of the stamp and the efforts."""
    t, stamp, _, _, effort = _joint_template(0, 0, 2)
    return t.buf, stamp, effort, t.reader(stamp, effort[0])


_RIGHT, _LEFT = (0, 1) if WHEEL_JOINTS[0] == RIGHT_WHEEL_JOINT else (1, 0)  # in the templates


def wheel_states_bytes(ns: int, angles, rates, efforts) -> bytes:
    """The CDR bytes of :func:`encode_wheel_states`'s message (what the plant publishes)."""
    template, stamp, angle, rate, effort, _ = _wheels()
    buf = template.copy()
    _put_stamp(buf, stamp, ns)
    for (offset, pack), pair in ((angle, angles), (rate, rates), (effort, efforts)):
        pack.pack_into(buf, offset, float(pair[0]), float(pair[1]))
    return bytes(buf)


def torque_command_bytes(ns: int, tau_r: float, tau_l: float) -> bytes:
    """The CDR bytes of :func:`encode_torque_command`'s message (what a controller publishes)."""
    template, stamp, (offset, pack), _ = _command()
    buf = template.copy()
    _put_stamp(buf, stamp, ns)
    pack.pack_into(buf, offset, float(tau_r), float(tau_l))
    return bytes(buf)


def decode_wheel_states(msg) -> tuple[WheelPair, WheelPair]:
    """(rates [rad/s], applied torques [N m]) of one /wheel_states, given typed or as CDR bytes;
    CodecError unless it names the two joints with two rates and two efforts."""
    numbers = _wheels()[5](msg) if isinstance(msg, bytes) else None
    if numbers is not None:  # the plant's layout: ns, rates, efforts
        rate, effort = numbers[2:4], numbers[4:6]
        return (WheelPair(rate[_RIGHT], rate[_LEFT]), WheelPair(effort[_RIGHT], effort[_LEFT]))
    _, names, rate, effort = _joint_state(msg)
    r, left = _wheel_order(names)
    if len(rate) != 2 or len(effort) != 2:
        raise CodecError('effort', f'{len(rate)} rates and {len(effort)} efforts')
    return WheelPair(rate[r], rate[left]), WheelPair(effort[r], effort[left])


def decode_torque_command(msg) -> tuple[int, float, float]:
    """(stamp [ns], tau_r, tau_l) of a /wheel_torque_cmd, given typed or as CDR bytes. CodecError,
    with ``reason`` one of ``joints`` (not exactly the two wheel joints), ``effort`` (not two
    efforts) or ``not_finite``, for a command that must not be integrated."""
    numbers = _command()[3](msg) if isinstance(msg, bytes) else None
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
