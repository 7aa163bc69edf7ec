"""The nominal model of the differential-drive WMR of IMECE2003-43493 (eqs. 1-3 and the inertia and
Coriolis terms of eq. 2), with the offset d of the centre of mass P_c from the axle midpoint P_o
kept everywhere (docs/derivation.md). No friction: that is the plant's alone
(``wmr_dynamics_sim.model``).

The one home of these functions: the simulator integrates them (with friction) and the controllers
invert them (eq. 6), so that the controllers need not depend on the simulator's package.

With v = r/2 (omega_r + omega_l) and omega = c (omega_r - omega_l), c = r/(2b), eq. (2) reads
M Theta'' + C(Theta') = tau, with the constant inertia matrix M = J^T diag(m, I_o) J + I_w 1 (J maps
Theta' to (v, omega)), m = M_c + 2 m_w, I_o = J_c + M_c d^2 + 2 m_w b^2 + 2 I_m and
C = J^T (-M_c d omega^2, M_c d v omega).
"""
from __future__ import annotations

import math

import numpy as np

from . import numeric
from .shared import RobotParams

__all__ = ['wheel_to_body', 'body_to_wheel', 'body_jacobian', 'body_inertia', 'mass_matrix',
           'coriolis_terms', 'coriolis', 'kinematic_matrix', 'constraint_matrix']


def wheel_to_body(robot: RobotParams, omega_r: float, omega_l: float) -> tuple[float, float]:
    """(v, omega): forward speed of P_o and yaw rate from the wheel rates."""
    return 0.5 * robot.r * (omega_r + omega_l), robot.c * (omega_r - omega_l)


def body_to_wheel(robot: RobotParams, v: float, omega: float) -> tuple[float, float]:
    """(omega_r, omega_l) from the forward speed of P_o and the yaw rate."""
    return (v + robot.b * omega) / robot.r, (v - robot.b * omega) / robot.r


def body_jacobian(robot: RobotParams) -> np.ndarray:
    """J with (v, omega) = J Theta'."""
    return np.array([[0.5 * robot.r, 0.5 * robot.r], [robot.c, -robot.c]])


def body_inertia(robot: RobotParams) -> tuple[float, float]:
    """(m, I_o): total mass and moment of inertia about the vertical axis through P_o."""
    m = robot.mass + 2.0 * robot.wheel_mass
    inertia = (robot.inertia + robot.mass * robot.d ** 2 + 2.0 * robot.wheel_mass * robot.b ** 2
               + 2.0 * robot.wheel_inertia_diameter)
    return m, inertia


def mass_matrix(robot: RobotParams) -> np.ndarray:
    """M of eq. (2): symmetric positive definite, constant."""
    jac = body_jacobian(robot)
    m, inertia = body_inertia(robot)
    return jac.T @ np.diag([m, inertia]) @ jac + robot.wheel_inertia * np.eye(2)


coriolis_terms = numeric.coriolis
"""(C_r, C_l) = C(Theta') of eq. (2) for wheel radius ``r``, c = r/(2b) and md = M_c d:
``coriolis_terms(r, c, md, omega_r, omega_l)`` (compiled: :func:`wmr_common.numeric.coriolis`)."""


def coriolis(robot: RobotParams, omega_r: float, omega_l: float) -> np.ndarray:
    """C(Theta') of eq. (2): the centrifugal term of the offset centre of mass."""
    return np.array(coriolis_terms(robot.r, robot.c, robot.mass * robot.d, omega_r, omega_l))


def kinematic_matrix(robot: RobotParams, phi: float) -> np.ndarray:
    """S(q) of eq. (3) with d kept: q' = S Theta' for q = (x_c, y_c, theta_r, theta_l).

    Its first two rows are Phi_1 of eq. (9). With d = 0 it is the S printed in the paper.
    """
    c, b, d = robot.c, robot.b, robot.d
    cos, sin = math.cos(phi), math.sin(phi)
    return np.array([[c * (b * cos - d * sin), c * (b * cos + d * sin)],
                     [c * (b * sin + d * cos), c * (b * sin - d * cos)],
                     [1.0, 0.0],
                     [0.0, 1.0]])


def constraint_matrix(robot: RobotParams, phi: float) -> np.ndarray:
    """A(q) of eq. (1) with d kept: A q' = 0 for q = (x_c, y_c, theta_r, theta_l).

    Row 1: no lateral slip of the axle; row 2: rolling without slip. A S = 0.
    """
    cos, sin = math.cos(phi), math.sin(phi)
    cd = robot.c * robot.d
    return np.array([[-sin, cos, -cd, cd],
                     [-cos, -sin, 0.5 * robot.r, 0.5 * robot.r]])
