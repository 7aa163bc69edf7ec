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

The law, the inner loop and V are one compiled step, :func:`kanayama_control` (the interface's
``compiled``: ``wmr_controllers.interface``): the controller node, the offline runner and the batch
runner's kernel run it.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from wmr_common.conventions import Measurement, Reference
from wmr_common.numeric import jit, wrap
from wmr_common.params import DOUBLE, Param
from wmr_common.shared import RobotParams
from wmr_controllers import core
from wmr_controllers.controllers import VELOCITY_LOOP_SCHEMA, VelocityLoop
from wmr_controllers.core import (CP_D, CP_SIZE, M_COS, M_OMEGA, M_SIN, M_V, M_X, M_Y, M_YAW, R_VX,
                                  R_VY, R_X, R_Y, R_YAW, R_YAW_RATE, velocity_loop)
from wmr_controllers.interface import Controller

KANAYAMA_SCHEMA = (
    Param('k_x', DOUBLE, 10.0, 'gain on the longitudinal error e_x', '1/s', low=0.0,
          low_open=True),
    Param('k_y', DOUBLE, 64.0, 'gain on the lateral error e_y', '1/m^2', low=0.0, low_open=True),
    Param('k_theta', DOUBLE, 16.0, 'gain on the heading error sin(e_theta)', '1/m', low=0.0,
          low_open=True),
    *VELOCITY_LOOP_SCHEMA,
)


# the kind's own columns of its row, after core.controller_params' (those of its inner loop)
KP_KX, KP_KY, KP_KTHETA, KP_TV, KP_TW = range(CP_SIZE, CP_SIZE + 5)


@jit
def errors(cp, m, ref):
    """(e_x, e_y, e_theta): the reference posture of P_o in the robot frame."""
    d = cp[CP_D]
    dx = ref[R_X] - d * math.cos(ref[R_YAW]) - m[M_X]
    dy = ref[R_Y] - d * math.sin(ref[R_YAW]) - m[M_Y]
    cos, sin = m[M_COS], m[M_SIN]
    return cos * dx + sin * dy, -sin * dx + cos * dy, wrap(ref[R_YAW] - m[M_YAW])


@jit
def twist(cp, e_x, e_y, e_theta, ref):
    """(v, omega) of Kanayama's law for the errors (e_x, e_y, e_theta)."""
    v_r = ref[R_VX] * math.cos(ref[R_YAW]) + ref[R_VY] * math.sin(ref[R_YAW])
    return (v_r * math.cos(e_theta) + cp[KP_KX] * e_x,
            ref[R_YAW_RATE] + v_r * (cp[KP_KY] * e_y + cp[KP_KTHETA] * math.sin(e_theta)))


@jit
def kanayama_control(cp, o, m, ref, active):
    """V, and when ``active`` the torques of the inner loop towards Kanayama's twist (else zeros)."""
    e_x, e_y, e_theta = errors(cp, m, ref)
    v_c, omega_c = twist(cp, e_x, e_y, e_theta, ref)
    loop, tau_r, tau_l = velocity_loop(cp, o, m[M_V], m[M_OMEGA], v_c, omega_c, cp[KP_TV],
                                       cp[KP_TW], active)
    return (0.5 * (e_x * e_x + e_y * e_y) + (1.0 - math.cos(e_theta)) / cp[KP_KY] + loop, tau_r,
            tau_l)


class KanayamaController(Controller):
    """Kanayama's law (module docstring) on the inner (v, omega) loop."""

    kind = 'kanayama'
    SCHEMA = KANAYAMA_SCHEMA
    compiled = staticmethod(kanayama_control)

    def __init__(self, robot: RobotParams, loop: VelocityLoop, k_x: float, k_y: float,
                 k_theta: float):
        self.d = robot.d
        self.loop = loop
        self.k_x, self.k_y, self.k_theta = float(k_x), float(k_y), float(k_theta)
        # the compiled step's row: the inner loop's, then the gains and the loop's time constants
        self.params = np.concatenate([loop.params, [self.k_x, self.k_y, self.k_theta,
                                                    *loop.time_constant]])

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
        return errors(self.params, core.measurement(m), core.reference(ref))

    def twist(self, m: Measurement, ref: Reference) -> tuple[float, float]:
        """(v, omega) of Kanayama's law."""
        r = core.reference(ref)
        return twist(self.params, *errors(self.params, core.measurement(m), r), r)

    def observe(self, stamp: float, omega_r: float, omega_l: float, applied: tuple[float, float]) -> None:
        self.loop.observe(stamp, omega_r, omega_l, applied)

    def torques(self, m: Measurement, ref: Reference) -> tuple[float, float]:
        _, tau_r, tau_l = kanayama_control(self.params, self.loop.observer.state,
                                           core.measurement(m), core.reference(ref), True)
        return tau_r, tau_l

    def lyapunov(self, m: Measurement, ref: Reference) -> float:
        return kanayama_control(self.params, self.loop.observer.state, core.measurement(m),
                                core.reference(ref), False)[0]
