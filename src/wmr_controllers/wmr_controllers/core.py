"""The controllers' step rules, compiled (numba): the disturbance observer, the limits, eq. (6) of
the nominal model, and Controllers 1 and 2 (``controllers.py`` describes them). The one home of
this arithmetic: the controller classes call these functions, so the controller nodes, the
supervisor's Lyapunov copies and the offline runner run them, and the batch kernel
(``wmr_robustness.kernel``) calls the same functions inside its compiled step.

A controller's parameters are one float64 row (:func:`controller_params`, columns ``CP_*``); its
observer's state one more (``O_*``). A measurement is the 7-tuple (x, y, yaw, v, omega, cos yaw,
sin yaw) and a reference the 9-tuple (x, y, yaw, vx, vy, yaw rate, ax, ay, yaw acceleration) of
``wmr_common.conventions``' fields (:func:`measurement`, :func:`reference`).
"""
from __future__ import annotations

import math

import numpy as np

from wmr_common.model import body_jacobian, mass_matrix
from wmr_common.numeric import clip, coriolis, jit, wrap
from wmr_common.shared import Limits, RobotParams

# a controller's parameters: robot, gains, period, J, J^-1, M, J M^-1 (row-major 2x2), P (row-major
# 4x4), observer gain, compensation, limits, the second-order observer's two gains (0: none)
(CP_R, CP_B, CP_C, CP_D, CP_MD, CP_KP0, CP_KP1, CP_KD0, CP_KD1, CP_PERIOD) = range(10)
CP_J, CP_JI, CP_M, CP_JM, CP_P = 10, 14, 18, 22, 26
CP_GAIN, CP_COMP, CP_AMAX, CP_LAT, CP_VMAX, CP_L1, CP_L2 = 42, 43, 44, 45, 46, 47, 48
CP_SIZE = 49

# an observer's state: whether it has seen a step, that step's stamp and wheel rates, the estimate,
# and the second-order observer's estimate of (v, omega)
O_SEEN, O_STAMP, O_WR, O_WL, O_EV, O_EW, O_XV, O_XW = range(8)
O_SIZE = 8

# a measurement (M_) and a reference (R_), as tuples
M_X, M_Y, M_YAW, M_V, M_OMEGA, M_COS, M_SIN = range(7)
R_X, R_Y, R_YAW, R_VX, R_VY, R_YAW_RATE, R_AX, R_AY, R_YAW_ACCEL = range(9)


def controller_params(robot: RobotParams, limits: Limits, period: float,
                      kp=(0.0, 0.0), kd=(0.0, 0.0), p=None, gain: float = 1.0,
                      compensation: bool = True, bandwidth: float = 0.0) -> np.ndarray:
    """The row (``CP_*``) of a controller on the nominal ``robot`` under ``limits``: gains ``kp``,
    ``kd`` and the Lyapunov matrix ``p`` (4x4; None: zeros) of an input-output linearising
    controller, the observer's ``gain``, whether the estimate is compensated, and the
    ``bandwidth`` [rad/s] of the second-order observer (0: the one-period one, :func:`observe`)."""
    jac = body_jacobian(robot)
    mass = mass_matrix(robot)
    row = np.zeros(CP_SIZE)
    row[:CP_J] = (robot.r, robot.b, robot.c, robot.d, robot.mass * robot.d, *kp, *kd, period)
    for at, matrix in ((CP_J, jac), (CP_JI, np.linalg.inv(jac)), (CP_M, mass),
                       (CP_JM, jac @ np.linalg.inv(mass)), (CP_P, np.zeros((4, 4)) if p is None else p)):
        row[at:at + matrix.size] = np.asarray(matrix, dtype=float).ravel()
    l1 = l2 = 0.0
    if bandwidth > 0.0:  # both poles of the estimation error at z = exp(-bandwidth T)
        pole = math.exp(-bandwidth * period)
        l1, l2 = 1.0 - pole * pole, (1.0 - pole) ** 2
    row[CP_GAIN:] = (gain, 1.0 if compensation else 0.0, limits.max_angular_accel,
                     limits.max_lateral_accel, limits.max_speed, l1, l2)
    return row


def measurement(m) -> tuple:
    """The tuple of a ``wmr_common.conventions.Measurement``."""
    yaw = m.yaw
    return (float(m.x), float(m.y), float(yaw), float(m.v), float(m.omega), math.cos(yaw),
            math.sin(yaw))


def reference(ref) -> tuple:
    """The tuple of a ``wmr_common.conventions.Reference`` (or ``Sample``)."""
    return (float(ref.x), float(ref.y), float(ref.yaw), float(ref.vx), float(ref.vy),
            float(ref.yaw_rate), float(ref.ax), float(ref.ay), float(ref.yaw_accel))


def path_table(points) -> np.ndarray:
    """The table (N, 3) of a path follower's path (``compiled`` steps with a state,
    ``wmr_controllers.interface``): the poses (x, y) of ``points`` (/reference_path), and the arc
    length along them from the first."""
    xy = np.asarray(points, dtype=float).reshape(-1, 2)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    return np.column_stack([xy, arc])


@jit
def matvec(cp, at, x0, x1):
    """``a @ (x0, x1)`` for the 2x2 ``a = cp[at:at + 4]`` (row-major)."""
    return cp[at] * x0 + cp[at + 1] * x1, cp[at + 2] * x0 + cp[at + 3] * x1


@jit
def solve2(a00, a01, a10, a11, b0, b1):
    """x with a x = b for the 2x2 ``a``: LU with partial pivoting (the row of the larger |a_i0|
    first, the first on a tie), then the two triangular solves."""
    if abs(a10) > abs(a00):
        a00, a01, a10, a11, b0, b1 = a10, a11, a00, a01, b1, b0
    lower = a10 * (1.0 / a00)
    x1 = (b1 - lower * b0) / (a11 - lower * a01)
    return (b0 - x1 * a01) / a00, x1


@jit
def observe(cp, o, stamp, omega_r, omega_l, applied_r, applied_l):
    """The disturbance observer's step (``controllers.DisturbanceObserver``). The nominal
    acceleration of the last period is J M^-1 (tau - C(Theta'_prev)); after a first step, on each
    later one:

    * one-period (``CP_L1`` 0): the residual, (v, omega)' measured (the difference of the rates)
      minus the nominal, moves the estimate (o[O_EV], o[O_EW]) by the gain towards it;
    * second-order (``CP_L1`` > 0): the prediction of (v, omega) over the period (the estimate of
      the last one plus T times the nominal acceleration and the estimated disturbance) is
      corrected by l1 times its error against the measured (v, omega), the estimate by
      l2 / T times it. The estimation error then has both poles at exp(-bandwidth T)
      (docs/derivation.md): the measurement noise enters as noise on (v, omega), not on its
      difference over one period."""
    r, c = cp[CP_R], cp[CP_C]
    v1, w1 = 0.5 * r * (omega_r + omega_l), c * (omega_r - omega_l)
    if o[O_SEEN] != 0.0 and stamp > o[O_STAMP]:
        dt = stamp - o[O_STAMP]
        cr, cl = coriolis(r, c, cp[CP_MD], o[O_WR], o[O_WL])
        n0, n1 = matvec(cp, CP_JM, applied_r - cr, applied_l - cl)
        if cp[CP_L1] > 0.0:
            pv, pw = o[O_XV] + dt * (n0 + o[O_EV]), o[O_XW] + dt * (n1 + o[O_EW])
            ev, ew = v1 - pv, w1 - pw
            o[O_XV], o[O_XW] = pv + cp[CP_L1] * ev, pw + cp[CP_L1] * ew
            o[O_EV] = o[O_EV] + cp[CP_L2] * ev / dt
            o[O_EW] = o[O_EW] + cp[CP_L2] * ew / dt
        else:
            v0, w0 = 0.5 * r * (o[O_WR] + o[O_WL]), c * (o[O_WR] - o[O_WL])
            rv = (v1 - v0) / dt - n0
            rw = (w1 - w0) / dt - n1
            gain = cp[CP_GAIN]
            o[O_EV] = o[O_EV] + gain * (rv - o[O_EV])
            o[O_EW] = o[O_EW] + gain * (rw - o[O_EW])
    else:
        o[O_XV], o[O_XW] = v1, w1
    o[O_SEEN], o[O_STAMP], o[O_WR], o[O_WL] = 1.0, stamp, omega_r, omega_l


@jit
def limit_accelerations(a_max, lateral, max_speed, period, v, omega, v_dot, omega_dot):
    """The paper's limits on the requested body accelerations (``limits.py`` describes them)."""
    omega_dot = clip(omega_dot, -a_max, a_max)
    if v != 0.0:
        omega_cap = lateral / abs(v)
        # omega' that keeps omega_next in [-omega_cap, omega_cap], within the angular limit
        low = max(-a_max, (-omega_cap - omega) / period)
        high = min(a_max, (omega_cap - omega) / period)
        if low <= high:
            omega_dot = clip(omega_dot, low, high)
        else:  # |omega| is beyond the band by more than one period can correct: brake at the limit
            omega_dot = -a_max if omega > 0.0 else a_max
    omega_next = omega + omega_dot * period
    v_cap = max_speed
    if omega_next != 0.0:
        v_cap = min(v_cap, lateral / abs(omega_next))
    return clip(v_dot, (-v_cap - v) / period, (v_cap - v) / period), omega_dot


@jit
def body_torques(cp, o, v, omega, v_dot, omega_dot):
    """The torques (tau_r, tau_l) that give the body accelerations (v', omega') at (v, omega): the
    limits, less the observer's estimate when compensating, through eq. (6) of the nominal model,
    tau = M J^-1 (v', omega') + C(Theta')."""
    v_dot, omega_dot = limit_accelerations(cp[CP_AMAX], cp[CP_LAT], cp[CP_VMAX], cp[CP_PERIOD],
                                           v, omega, v_dot, omega_dot)
    if cp[CP_COMP] != 0.0:
        v_dot, omega_dot = v_dot - o[O_EV], omega_dot - o[O_EW]
    u0, u1 = matvec(cp, CP_JI, v_dot, omega_dot)
    r, b = cp[CP_R], cp[CP_B]
    cr, cl = coriolis(r, cp[CP_C], cp[CP_MD], (v + b * omega) / r, (v - b * omega) / r)
    t0, t1 = matvec(cp, CP_M, u0, u1)
    return t0 + cr, t1 + cl


@jit
def velocity_loop(cp, o, v, omega, v_c, omega_c, t_v, t_w, active):
    """The inner loop of a kinematic controller (``controllers.VelocityLoop``) at (v, omega)
    towards the twist (v_c, omega_c): its Lyapunov term (T_v e_v)^2 / 2 + (T_omega e_omega)^2 / 2,
    and when ``active`` the torques asking v' = (v_c - v) / T_v, omega' = (omega_c - omega) /
    T_omega (else zeros)."""
    loop = 0.5 * (t_v * (v_c - v)) ** 2 + 0.5 * (t_w * (omega_c - omega)) ** 2
    if not active:
        return loop, 0.0, 0.0
    tau_r, tau_l = body_torques(cp, o, v, omega, (v_c - v) / t_v, (omega_c - omega) / t_w)
    return loop, tau_r, tau_l


@jit
def quadratic(cp, e):
    """e^T P e, each (e P)_j summed from its first term on, then their products with e_j likewise."""
    p = cp[CP_P:CP_P + 16]
    quad = 0.0
    for j in range(4):
        quad += (((e[0] * p[j] + e[1] * p[4 + j]) + e[2] * p[8 + j]) + e[3] * p[12 + j]) * e[j]
    return quad


@jit
def outer_loop(cp, e, ff0, ff1):
    """nu = y_r'' - K_d e' - K_p e."""
    return (ff0 - cp[CP_KD0] * e[1] - cp[CP_KP0] * e[0],
            ff1 - cp[CP_KD1] * e[3] - cp[CP_KP1] * e[2])


@jit
def position_errors(cp, m, ref):
    """Controller 1's e = (x_c - x_r, x_c' - x_r', y_c - y_r, y_c' - y_r') for P_c."""
    d, cos, sin = cp[CP_D], m[M_COS], m[M_SIN]
    vx = m[M_V] * cos - d * m[M_OMEGA] * sin
    vy = m[M_V] * sin + d * m[M_OMEGA] * cos
    return (m[M_X] + d * cos - ref[R_X], vx - ref[R_VX], m[M_Y] + d * sin - ref[R_Y],
            vy - ref[R_VY])


@jit
def position_control(cp, o, m, ref, active):
    """Controller 1: V_1 = e^T P e + 1 - cos(phi - phi_r), and when ``active`` the torques of
    U = Phi_1^-1 (nu - Phi_1' Theta') (eqs. 8, 9), else zeros."""
    e = position_errors(cp, m, ref)
    v = quadratic(cp, e) + (1.0 - math.cos(m[M_YAW] - ref[R_YAW]))
    if not active:
        return v, 0.0, 0.0
    nu0, nu1 = outer_loop(cp, e, ref[R_AX], ref[R_AY])
    d, b, c, w, cos, sin = cp[CP_D], cp[CP_B], cp[CP_C], m[M_OMEGA], m[M_COS], m[M_SIN]
    w2 = w ** 2
    # Phi_1' Theta' = v omega h_perp - d omega^2 h
    r0 = nu0 - (-m[M_V] * w * sin - d * w2 * cos)
    r1 = nu1 - (m[M_V] * w * cos - d * w2 * sin)
    a00, a01 = c * (b * cos - d * sin), c * (b * cos + d * sin)
    a10, a11 = c * (b * sin + d * cos), c * (b * sin - d * cos)
    u0, u1 = solve2(a00, a01, a10, a11, r0, r1)
    tau_r, tau_l = body_torques(cp, o, m[M_V], m[M_OMEGA], *matvec(cp, CP_J, u0, u1))
    return v, tau_r, tau_l


@jit
def heading_errors(cp, m, ref):
    """Controller 2's e = (eta - eta_r, eta' - eta_r', phi - phi_r, phi' - phi_r')."""
    d, cos, sin = cp[CP_D], m[M_COS], m[M_SIN]
    along = (ref[R_X] - (m[M_X] + d * cos)) * cos + (ref[R_Y] - (m[M_Y] + d * sin)) * sin
    eta_r_dot = ref[R_VX] * cos + ref[R_VY] * sin
    return (-along, m[M_V] - eta_r_dot, -wrap(ref[R_YAW] - m[M_YAW]),
            m[M_OMEGA] - ref[R_YAW_RATE])


@jit
def heading_control(cp, o, m, ref, active):
    """Controller 2: V_2 = e^T P e + (x_e^2 + y_e^2) / 2, and when ``active`` the torques of
    U = J^-1 nu (Phi_2 = J, Phi_2' = 0: eq. 11), else zeros."""
    e = heading_errors(cp, m, ref)
    d, cos, sin = cp[CP_D], m[M_COS], m[M_SIN]
    dx = m[M_X] + d * cos - ref[R_X]
    dy = m[M_Y] + d * sin - ref[R_Y]
    v = quadratic(cp, e) + 0.5 * (dx * dx + dy * dy)  # x_e^2 + y_e^2 is invariant under the rotation
    if not active:
        return v, 0.0, 0.0
    nu0, nu1 = outer_loop(cp, e, ref[R_AX] * cos + ref[R_AY] * sin, ref[R_YAW_ACCEL])
    # J U = nu: the body accelerations are nu itself
    tau_r, tau_l = body_torques(cp, o, m[M_V], m[M_OMEGA], nu0, nu1)
    return v, tau_r, tau_l
