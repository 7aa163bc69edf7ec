"""Kanayama's kinematic tracking controller (Y. Kanayama, Y. Kimura, F. Miyazaki, T. Noguchi,
"A stable tracking control method for an autonomous mobile robot", ICRA 1990), a controller kind
of ``wmr_controllers`` published through the entry point ``kanayama`` of group
``wmr_controllers.kinds`` (setup.py).

The law: with the reference posture (x_r, y_r, theta_r) and velocities (v_r, omega_r), and the
error posture in the robot frame

    e_x = cos(theta) (x_r - x) + sin(theta) (y_r - y)
    e_y = -sin(theta) (x_r - x) + cos(theta) (y_r - y)
    e_theta = wrap(theta_r - theta),

the twist is

    v = v_r cos(e_theta) + k_x e_x
    omega = omega_r + v_r (k_y e_y + k_theta sin(e_theta)).

The law is for the axle midpoint P_o, which moves along the heading; the reference here is that of
the centre of mass P_c (d ahead of P_o), so the reference posture of P_o is d behind it along the
reference heading, (x_r, y_r) = (x_ref - d cos(theta_ref), y_ref - d sin(theta_ref)),
theta_r = theta_ref: at zero error P_c is on the reference. v_r is the reference velocity along
its heading and omega_r its heading rate.

The twist goes to the wheels through the inner (v, omega) loop of the Nav2 peer
(``wmr_controllers.controllers.VelocityLoop``: first order, the limits, the nominal model,
disturbance compensation), a new twist every control period.

Lyapunov function (Kanayama's, plus the inner loop's error): V = (e_x^2 + e_y^2) / 2 +
(1 - cos(e_theta)) / k_y + (T_v e_v)^2 / 2 + (T_omega e_omega)^2 / 2.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

from wmr_common.conventions import Measurement, Reference, wrap_angle
from wmr_common.params import DOUBLE, Param
from wmr_common.shared import RobotParams
from wmr_controllers.controllers import VELOCITY_LOOP_SCHEMA, VelocityLoop
from wmr_controllers.interface import Controller

KANAYAMA_SCHEMA = (
    Param('k_x', DOUBLE, 10.0, 'gain on the longitudinal error e_x', '1/s', low=0.0,
          low_open=True),
    Param('k_y', DOUBLE, 64.0, 'gain on the lateral error e_y', '1/m^2', low=0.0, low_open=True),
    Param('k_theta', DOUBLE, 16.0, 'gain on the heading error sin(e_theta)', '1/m', low=0.0,
          low_open=True),
    *VELOCITY_LOOP_SCHEMA,
)


class KanayamaController(Controller):
    """Kanayama's law (module docstring) on the inner (v, omega) loop."""

    kind = 'kanayama'
    SCHEMA = KANAYAMA_SCHEMA

    def __init__(self, robot: RobotParams, loop: VelocityLoop, k_x: float, k_y: float,
                 k_theta: float):
        self.d = robot.d
        self.loop = loop
        self.k_x, self.k_y, self.k_theta = float(k_x), float(k_y), float(k_theta)

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'KanayamaController':
        return cls(RobotParams.from_values(values), VelocityLoop.from_values(values),
                   values['k_x'], values['k_y'], values['k_theta'])

    @property
    def needs_wheel_states(self) -> bool:  # type: ignore[override]  # the interface's default is a class attribute
        return self.loop.compensation

    def describe(self) -> str:
        return f'k_x={self.k_x:g}, k_y={self.k_y:g}, k_theta={self.k_theta:g}, {self.loop.describe()}'

    def errors(self, m: Measurement, ref: Reference) -> tuple[float, float, float]:
        """(e_x, e_y, e_theta): the reference posture of P_o in the robot frame."""
        cos_r, sin_r = math.cos(ref.yaw), math.sin(ref.yaw)
        dx = ref.x - self.d * cos_r - m.x
        dy = ref.y - self.d * sin_r - m.y
        cos, sin = math.cos(m.yaw), math.sin(m.yaw)
        return cos * dx + sin * dy, -sin * dx + cos * dy, wrap_angle(ref.yaw - m.yaw)

    def twist(self, m: Measurement, ref: Reference) -> tuple[float, float]:
        """(v, omega) of Kanayama's law."""
        e_x, e_y, e_theta = self.errors(m, ref)
        v_r = ref.vx * math.cos(ref.yaw) + ref.vy * math.sin(ref.yaw)
        return (v_r * math.cos(e_theta) + self.k_x * e_x,
                ref.yaw_rate + v_r * (self.k_y * e_y + self.k_theta * math.sin(e_theta)))

    def observe(self, stamp: float, omega_r: float, omega_l: float, applied: tuple[float, float]) -> None:
        self.loop.observe(stamp, omega_r, omega_l, applied)

    def torques(self, m: Measurement, ref: Reference) -> tuple[float, float]:
        return self.loop.torques(m, *self.twist(m, ref))

    def lyapunov(self, m: Measurement, ref: Reference) -> float:
        e_x, e_y, e_theta = self.errors(m, ref)
        return (0.5 * (e_x * e_x + e_y * e_y) + (1.0 - math.cos(e_theta)) / self.k_y
                + self.loop.lyapunov(m, *self.twist(m, ref)))
