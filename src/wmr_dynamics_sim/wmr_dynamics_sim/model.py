"""Dynamic model of the differential-drive WMR of IMECE2003-43493 (eqs. 1-5), with the offset d of
the centre of mass P_c from the axle midpoint P_o kept everywhere (docs/derivation.md).

State vector (numpy array of 7, SI units)::

    s = [x, y, phi, theta_r, theta_l, omega_r, omega_l]

(x, y) is P_o in ``odom`` (``base_link``), phi the heading, theta the wheel angles and omega the
wheel rates. With v = r/2 (omega_r + omega_l) and omega = c (omega_r - omega_l), c = r/(2b):

    m (v' - d_m omega^2) = F,     I_o omega' + m d_m v omega = N,

where m = M_c + 2 m_w, m d_m = M_c d, I_o = J_c + M_c d^2 + 2 m_w b^2 + 2 I_m, F = (tau_r + tau_l)/r
and N = b (tau_r - tau_l)/r. In wheel coordinates this is eq. (2), M Theta'' + C(Theta') = tau, with
the constant inertia matrix M = J^T diag(m, I_o) J + I_w 1 (J maps Theta' to (v, omega)) and
C = J^T (-M_c d omega^2, M_c d v omega).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from wmr_common.model import (body_inertia, body_jacobian, body_to_wheel, constraint_matrix,
                              coriolis, coriolis_terms, kinematic_matrix, mass_matrix,
                              wheel_to_body)
from wmr_common import numeric
from wmr_common.shared import RobotParams

# The friction-free terms are the nominal model's (wmr_common.model), named here too for the
# plant's callers.
__all__ = ['STATE_SIZE', 'X', 'Y', 'PHI', 'THETA_R', 'THETA_L', 'OMEGA_R', 'OMEGA_L', 'Friction',
           'NO_FRICTION', 'Model', 'Integrator', 'initial_state', 'odom_fields', 'wheel_to_body',
           'body_to_wheel', 'body_jacobian', 'body_inertia', 'mass_matrix', 'coriolis_terms',
           'coriolis', 'kinematic_matrix', 'constraint_matrix']

STATE_SIZE = 7
X, Y, PHI, THETA_R, THETA_L, OMEGA_R, OMEGA_L = range(STATE_SIZE)


@dataclass(frozen=True)
class Friction:
    """Coulomb and viscous friction torque at each wheel, a disturbance the controllers do not model.

    tau_f = -(coulomb * tanh(omega / coulomb_smoothing) + viscous * omega).

    The Coulomb term is sign(omega) regularised by tanh over ``coulomb_smoothing`` [rad/s]: at zero
    wheel speed it is zero, so a robot at rest with zero torque stays at rest, and below about
    ``coulomb_smoothing`` it behaves as a steep viscous term (there is no stiction: a torque below
    the Coulomb level lets the wheel creep at a rate of that order instead of holding it).
    """

    enabled: bool = True
    coulomb: float = 0.01
    viscous: float = 0.0005
    coulomb_smoothing: float = 0.5

    def torque(self, omega: float) -> float:
        """The friction torque [N m] at a wheel turning at ``omega`` [rad/s] (the compiled rule the
        model runs: ``wmr_common.numeric.friction_torque``)."""
        return numeric.friction_torque(self._row, omega)

    @cached_property
    def _row(self) -> np.ndarray:
        return numeric.plant_params(1.0, 1.0, 0.0, np.eye(2), self)


NO_FRICTION = Friction(enabled=False)


class Model:
    """Right-hand side of eq. (5) and its integration under a zero-order hold of the torques."""

    def __init__(self, robot: RobotParams, friction: Friction = NO_FRICTION):
        self.robot = robot
        self.friction = friction
        m, inertia = body_inertia(robot)
        self._m, self._inertia = m, inertia
        # the plant's row of the compiled step rules (wmr_common.numeric)
        self.params = numeric.plant_params(robot.r, robot.c, robot.mass * robot.d,
                                           np.linalg.inv(mass_matrix(robot)), friction)

    def wheel_accelerations(self, omega_r: float, omega_l: float, tau_r: float,
                            tau_l: float) -> tuple[float, float]:
        """Theta'' = M^-1 (tau + tau_friction - C(Theta'))."""
        return numeric.wheel_accelerations(self.params, omega_r, omega_l, tau_r, tau_l)

    def derivative(self, s, tau_r: float, tau_l: float) -> list[float]:
        """s' for state ``s`` under wheel torques (tau_r, tau_l)."""
        return list(numeric.derivative(self.params, _state(s), tau_r, tau_l))

    def rk4(self, s, tau_r: float, tau_l: float, h: float) -> list[float]:
        """One classical Runge-Kutta step of length ``h`` with constant torques."""
        return list(numeric.rk4(self.params, _state(s), tau_r, tau_l, h))

    def kinetic_energy(self, s) -> float:
        """T = 1/2 Theta'^T M Theta' (wheel spin included)."""
        v, omega = wheel_to_body(self.robot, s[OMEGA_R], s[OMEGA_L])
        spin = 0.5 * self.robot.wheel_inertia * (s[OMEGA_R] ** 2 + s[OMEGA_L] ** 2)
        return 0.5 * self._m * v * v + 0.5 * self._inertia * omega * omega + spin


class Integrator:
    """Advances the state by one control period of ``substeps`` RK4 steps, torques held (ZOH)."""

    def __init__(self, model: Model, period: float, substeps: int):
        if substeps < 1:
            raise ValueError('substeps must be >= 1')
        self.model = model
        self.period = period
        self.substeps = substeps
        self.h = period / substeps

    def step(self, s, tau_r: float, tau_l: float) -> np.ndarray:
        """The state one control period after ``s`` under the torques (tau_r, tau_l)."""
        return np.array(numeric.integrate(self.model.params, _state(s), float(tau_r),
                                          float(tau_l), self.h, self.substeps))


def _state(s) -> tuple:
    """The 7-tuple of Python floats the compiled rules take (one type, one compiled version)."""
    return tuple([float(v) for v in s])


def initial_state(x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    """At rest at pose (x, y, yaw) of P_o, wheel angles zero."""
    return np.array([x, y, yaw, 0.0, 0.0, 0.0, 0.0])


def odom_fields(robot: RobotParams, s) -> tuple[float, float, float, float, float, float, float, float]:
    """The float64 fields the plant publishes on /odom for state ``s``:
    (x, y, qx, qy, qz, qw, v, omega), pose of P_o and twist in base_link."""
    from wmr_common.conventions import yaw_to_quaternion
    v, omega = wheel_to_body(robot, s[OMEGA_R], s[OMEGA_L])
    qx, qy, qz, qw = yaw_to_quaternion(s[PHI])
    return float(s[X]), float(s[Y]), qx, qy, qz, qw, v, omega
