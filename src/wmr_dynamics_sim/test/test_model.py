"""The WMR model (wmr_dynamics_sim.model) against derivations written here, independently of it.

The second derivation of the dynamics is Lagrange-d'Alembert in the full coordinates
q = (x_c, y_c, phi, theta_r, theta_l) of three rigid bodies (the platform, centre of mass P_c,
and the two wheels on the axle through P_o = P_c - d h), with the three velocity constraints
(no lateral slip of the axle, each wheel rolls) and their multipliers, solved as a KKT system.
Nothing of it is taken from the model: not M, not C, not the reduction to wheel coordinates.

Conventions of this file: h = (cos phi, sin phi), h_perp = (-sin phi, cos phi); the right wheel
is at P_o - b h_perp, the left at P_o + b h_perp; v is the forward speed of P_o and w the yaw rate.
"""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from wmr_common.shared import RobotParams
from wmr_dynamics_sim.model import (NO_FRICTION, Friction, Integrator, Model, constraint_matrix,
                                    coriolis, initial_state, kinematic_matrix, mass_matrix,
                                    odom_fields)

PAPER = RobotParams()  # Table 2: d = 1 cm, b = 10 cm, r = 3 cm, M_c = 5 kg, J_c = 0.01 kg m^2

SETTINGS = settings(deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])


# --- strategies ------------------------------------------------------------------------------------

def robots(wheels: bool = True):
    """Admissible robots: d, b, r, M_c, J_c > 0; wheel mass and inertias >= 0 (optionally zero)."""
    pos = lambda lo, hi: st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    wheel = (lambda lo, hi: pos(lo, hi)) if wheels else (lambda lo, hi: st.just(0.0))
    return st.builds(RobotParams, d=pos(1e-3, 0.2), b=pos(0.03, 0.4), r=pos(0.01, 0.2),
                     mass=pos(0.5, 50.0), inertia=pos(1e-3, 2.0), wheel_mass=wheel(0.0, 3.0),
                     wheel_inertia=wheel(0.0, 0.05), wheel_inertia_diameter=wheel(0.0, 0.05))


rates = st.floats(-40.0, 40.0, allow_nan=False)      # wheel rates [rad/s]
torques = st.floats(-2.0, 2.0, allow_nan=False)      # wheel torques [N m]
angles = st.floats(-10.0, 10.0, allow_nan=False)     # heading [rad]


# --- independent kinematics ------------------------------------------------------------------------

def body_rates(robot, omega_r, omega_l):
    """(v, w) from the rolling of each wheel: v + b w = r omega_r, v - b w = r omega_l."""
    return robot.r * (omega_r + omega_l) / 2.0, robot.r * (omega_r - omega_l) / (2.0 * robot.b)


def centre_velocity(robot, phi, v, w):
    """Velocity of P_c = P_o + d h:  v h + d w h_perp."""
    return (v * math.cos(phi) - robot.d * w * math.sin(phi),
            v * math.sin(phi) + robot.d * w * math.cos(phi))


def kinetic_energy(robot, omega_r, omega_l):
    """Sum over the three bodies of 1/2 m |velocity of centre|^2 + 1/2 (rotational inertia) rate^2."""
    v, w = body_rates(robot, omega_r, omega_l)
    # platform: translation of P_c (|v h + d w h_perp|^2 = v^2 + d^2 w^2) and J_c about P_c
    t = 0.5 * robot.mass * (v * v + (robot.d * w) ** 2) + 0.5 * robot.inertia * w * w
    # wheel centres P_o -/+ b h_perp move at (v +/- b w) h; spin about the axle and yaw
    for speed, spin in ((v + robot.b * w, omega_r), (v - robot.b * w, omega_l)):
        t += 0.5 * robot.wheel_mass * speed * speed
        t += 0.5 * robot.wheel_inertia * spin * spin + 0.5 * robot.wheel_inertia_diameter * w * w
    return t


def friction_torque(f, omega):
    """tau_f = -(F_c tanh(omega / omega_s) + b_v omega) (zero when disabled)."""
    if not f.enabled:
        return 0.0
    return -(f.coulomb * math.tanh(omega / f.coulomb_smoothing) + f.viscous * omega)


# --- the second derivation: Lagrange-d'Alembert with multipliers ------------------------------------

def kkt_accelerations(robot, phi, omega_r, omega_l, tau_r, tau_l, friction=NO_FRICTION):
    """Theta'' from the KKT system of the constrained three-body system in q = (x_c, y_c, phi,
    theta_r, theta_l).

    d'Alembert: sum_i m_i J_i^T (J_i q'' + a0_i) + I_rot q'' = Q + A^T lambda, with J_i the Jacobian
    of body i's centre, a0_i = -rho_i phi'^2 its velocity-product acceleration (rho_i = centre - P_c,
    a vector fixed in the body), I_rot = diag(0, 0, J_c + 2 I_m, I_w, I_w) and Q = (0, 0, 0, tau_r,
    tau_l) + friction: the motor torques act between platform and wheel about the horizontal axle,
    so their reaction does no work on (x_c, y_c, phi). Constraints A q' = 0:
        lateral:  -sin phi x_c' + cos phi y_c' - d phi' = 0         (P_o = P_c - d h moves along h)
        right:     cos phi x_c' + sin phi y_c' + b phi' - r theta_r' = 0
        left:      cos phi x_c' + sin phi y_c' - b phi' - r theta_l' = 0
    and A q'' + A' q' = 0.
    """
    d, b, r = robot.d, robot.b, robot.r
    cos, sin = math.cos(phi), math.sin(phi)
    h, hp = np.array([cos, sin]), np.array([-sin, cos])
    # velocities consistent with the constraints
    phid = r * (omega_r - omega_l) / (2.0 * b)
    v = r * (omega_r + omega_l) / 2.0
    pc_dot = v * h + d * phid * hp
    qd = np.array([pc_dot[0], pc_dot[1], phid, omega_r, omega_l])

    def body_jacobian(rho):
        """Jacobian of P_c + rho(phi) with respect to q (rho rotates with the body)."""
        jac = np.zeros((2, 5))
        jac[:, 0:2] = np.eye(2)
        jac[:, 2] = np.array([-rho[1], rho[0]])  # d rho / d phi = k x rho
        return jac

    bodies = [(robot.mass, np.zeros(2)),
              (robot.wheel_mass, -d * h - b * hp),   # right wheel
              (robot.wheel_mass, -d * h + b * hp)]   # left wheel
    mq = np.diag([0.0, 0.0, robot.inertia + 2.0 * robot.wheel_inertia_diameter,
                  robot.wheel_inertia, robot.wheel_inertia])
    bias = np.zeros(5)
    for mass, rho in bodies:
        jac = body_jacobian(rho)
        mq = mq + mass * jac.T @ jac
        bias = bias + mass * jac.T @ (-rho * phid * phid)
    q_force = np.array([0.0, 0.0, 0.0, tau_r + friction_torque(friction, omega_r),
                        tau_l + friction_torque(friction, omega_l)])
    a = np.array([[-sin, cos, -d, 0.0, 0.0],
                  [cos, sin, b, -r, 0.0],
                  [cos, sin, -b, 0.0, -r]])
    a_dot = phid * np.array([[-cos, -sin, 0.0, 0.0, 0.0],
                             [-sin, cos, 0.0, 0.0, 0.0],
                             [-sin, cos, 0.0, 0.0, 0.0]])
    assert np.allclose(a @ qd, 0.0, atol=1e-12 * (1.0 + np.abs(qd).max()))
    kkt = np.block([[mq, -a.T], [a, np.zeros((3, 3))]])
    rhs = np.concatenate([q_force - bias, -a_dot @ qd])
    sol = np.linalg.solve(kkt, rhs)
    return sol[3], sol[4], sol[5:]


def newton_euler_accelerations(robot, omega_r, omega_l, tau_r, tau_l):
    """Massless wheels: Newton-Euler of the platform in (v, w) with the lateral force lam at P_o.

    a(P_c) = (v' - d w^2) h + (v w + d w') h_perp;  M_c a(P_c) = F h + lam h_perp;
    J_c w' = N - d lam (lam acts at P_o, a distance d behind P_c);  F = (tau_r + tau_l)/r,
    N = b (tau_r - tau_l)/r. Solve the 3x3 linear system for (v', w', lam) and map back to wheels.
    """
    d, b, r, mc, jc = robot.d, robot.b, robot.r, robot.mass, robot.inertia
    v, w = body_rates(robot, omega_r, omega_l)
    f, n = (tau_r + tau_l) / r, b * (tau_r - tau_l) / r
    # unknowns (v', w', lam)
    lhs = np.array([[mc, 0.0, 0.0],
                    [0.0, mc * d, -1.0],
                    [0.0, jc, d]])
    rhs = np.array([f + mc * d * w * w, -mc * v * w, n])
    v_dot, w_dot, _ = np.linalg.solve(lhs, rhs)
    return (v_dot + b * w_dot) / r, (v_dot - b * w_dot) / r


# --- constraints and kinematics ----------------------------------------------------------------------

@SETTINGS
@given(robot=robots(), phi=angles)
def test_constraints_annihilate_the_kinematics(robot, phi):
    a, s = constraint_matrix(robot, phi), kinematic_matrix(robot, phi)
    assert a.shape == (2, 4) and s.shape == (4, 2)
    np.testing.assert_allclose(a @ s, 0.0, atol=1e-14)
    assert np.linalg.matrix_rank(s) == 2 and np.linalg.matrix_rank(a) == 2


@SETTINGS
@given(robot=robots(), phi=angles, omega_r=rates, omega_l=rates)
def test_kinematic_matrix_is_the_velocity_of_the_centre(robot, phi, omega_r, omega_l):
    """S Theta' = (x_c', y_c', theta_r', theta_l') with x_c' from differentiating P_o + d h."""
    v, w = body_rates(robot, omega_r, omega_l)
    expected = np.array([*centre_velocity(robot, phi, v, w), omega_r, omega_l])
    got = kinematic_matrix(robot, phi) @ np.array([omega_r, omega_l])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    # and the (independent) constraints of the paper's eq. (1), with d, hold for it
    a = np.array([[-math.sin(phi), math.cos(phi), -robot.c * robot.d, robot.c * robot.d],
                  [-math.cos(phi), -math.sin(phi), robot.r / 2.0, robot.r / 2.0]])
    np.testing.assert_allclose(a @ expected, 0.0, atol=1e-11)


@given(phi=angles)
def test_kinematic_matrix_reduces_to_the_printed_s_at_zero_offset(phi):
    robot = RobotParams(d=0.0)
    cb = robot.c * robot.b
    printed_s = np.array([[cb * math.cos(phi), cb * math.cos(phi)],
                          [cb * math.sin(phi), cb * math.sin(phi)],
                          [1.0, 0.0],
                          [0.0, 1.0]])
    printed_a = np.array([[-math.sin(phi), math.cos(phi), 0.0, 0.0],
                          [-math.cos(phi), -math.sin(phi), robot.r / 2.0, robot.r / 2.0]])
    np.testing.assert_allclose(kinematic_matrix(robot, phi), printed_s, atol=1e-15)
    np.testing.assert_allclose(constraint_matrix(robot, phi), printed_a, atol=1e-15)


@given(robot=robots(), phi=angles)
def test_top_rows_of_s_are_phi_1_of_eq_9(robot, phi):
    c, b, d = robot.c, robot.b, robot.d
    cos, sin = math.cos(phi), math.sin(phi)
    phi_1 = c * np.array([[b * cos - d * sin, b * cos + d * sin],
                          [b * sin + d * cos, b * sin - d * cos]])
    np.testing.assert_allclose(kinematic_matrix(robot, phi)[:2], phi_1, rtol=1e-13, atol=1e-15)


# --- inertia --------------------------------------------------------------------------------------

@SETTINGS
@given(robot=robots())
def test_mass_matrix_is_symmetric_positive_definite(robot):
    m = mass_matrix(robot)
    assert m.shape == (2, 2)
    np.testing.assert_allclose(m, m.T, rtol=0, atol=0)
    assert np.all(np.linalg.eigvalsh(m) > 0.0)


@SETTINGS
@given(robot=robots())
def test_mass_matrix_is_the_hessian_of_the_kinetic_energy(robot):
    """T = 1/2 Theta'^T M Theta': recover M by polarisation of the independent T."""
    e = np.eye(2)
    t = lambda x: kinetic_energy(robot, x[0], x[1])
    expected = np.array([[t(e[i] + e[j]) - t(e[i]) - t(e[j]) if i != j else 2.0 * t(e[i])
                          for j in range(2)] for i in range(2)])
    # the off-diagonal polarisation is a difference of energies up to |M| larger than itself: its
    # rounding scales with the largest entry
    np.testing.assert_allclose(mass_matrix(robot), expected, rtol=1e-12,
                               atol=1e-12 * np.abs(expected).max())


@SETTINGS
@given(robot=robots(), omega_r=rates, omega_l=rates)
def test_kinetic_energy_and_coriolis_does_no_work(robot, omega_r, omega_l):
    model = Model(robot)
    s = [0.0, 0.0, 0.0, 0.0, 0.0, omega_r, omega_l]
    expected = kinetic_energy(robot, omega_r, omega_l)
    assert model.kinetic_energy(s) == pytest.approx(expected, rel=1e-12, abs=1e-300)
    # C Theta' = 0 exactly; in floating point it is a sum of terms that cancel, so the tolerance
    # scales with the terms' magnitude (the centrifugal force m d w^2 and the force m d v w, each
    # through both wheels), not with the result's
    cor = coriolis(robot, omega_r, omega_l)
    v, w = body_rates(robot, omega_r, omega_l)
    md = robot.mass * robot.d
    terms = (0.5 * robot.r * md * w * w + robot.c * md * abs(v * w)) * (abs(omega_r) + abs(omega_l))
    assert cor @ np.array([omega_r, omega_l]) == pytest.approx(0.0, abs=1e-13 * terms + 1e-300)


def test_coriolis_vanishes_only_without_offset():
    assert np.all(coriolis(RobotParams(d=0.0), 20.0, -5.0) == 0.0)
    assert np.linalg.norm(coriolis(PAPER, 20.0, -5.0)) > 1e-3


# --- the accelerations against the second derivation -------------------------------------------------

@settings(deadline=None, max_examples=300)
@given(robot=robots(), phi=angles, omega_r=rates, omega_l=rates, tau_r=torques, tau_l=torques)
def test_wheel_accelerations_agree_with_lagrange_dalembert(robot, phi, omega_r, omega_l, tau_r, tau_l):
    got = Model(robot).wheel_accelerations(omega_r, omega_l, tau_r, tau_l)
    acc_r, acc_l, _ = kkt_accelerations(robot, phi, omega_r, omega_l, tau_r, tau_l)
    scale = 1.0 + abs(acc_r) + abs(acc_l)
    assert got[0] == pytest.approx(acc_r, rel=1e-9, abs=1e-9 * scale)
    assert got[1] == pytest.approx(acc_l, rel=1e-9, abs=1e-9 * scale)


@settings(deadline=None, max_examples=150)
@given(robot=robots(), phi=angles, omega_r=rates, omega_l=rates, tau_r=torques, tau_l=torques,
       coulomb=st.floats(0.0, 0.5), viscous=st.floats(0.0, 0.05), smoothing=st.floats(1e-3, 1.0))
def test_wheel_accelerations_with_friction_agree_with_lagrange_dalembert(
        robot, phi, omega_r, omega_l, tau_r, tau_l, coulomb, viscous, smoothing):
    friction = Friction(True, coulomb, viscous, smoothing)
    got = Model(robot, friction).wheel_accelerations(omega_r, omega_l, tau_r, tau_l)
    acc_r, acc_l, _ = kkt_accelerations(robot, phi, omega_r, omega_l, tau_r, tau_l, friction)
    scale = 1.0 + abs(acc_r) + abs(acc_l)
    assert got[0] == pytest.approx(acc_r, rel=1e-9, abs=1e-9 * scale)
    assert got[1] == pytest.approx(acc_l, rel=1e-9, abs=1e-9 * scale)


@settings(deadline=None, max_examples=200)
@given(robot=robots(wheels=False), omega_r=rates, omega_l=rates, tau_r=torques, tau_l=torques)
def test_wheel_accelerations_agree_with_newton_euler(robot, omega_r, omega_l, tau_r, tau_l):
    got = Model(robot).wheel_accelerations(omega_r, omega_l, tau_r, tau_l)
    expected = newton_euler_accelerations(robot, omega_r, omega_l, tau_r, tau_l)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * (1.0 + np.abs(expected).max()))


@settings(deadline=None, max_examples=100)
@given(robot=robots(wheels=False), phi=angles, omega_r=rates, omega_l=rates, tau_r=torques,
       tau_l=torques)
def test_lateral_force_of_the_two_derivations_agree(robot, phi, omega_r, omega_l, tau_r, tau_l):
    """The multiplier of the lateral constraint is the lateral force at the axle:
    lam = M_c (v w + d w') (the centripetal force of P_c), the same in both derivations."""
    acc_r, acc_l, lam = kkt_accelerations(robot, phi, omega_r, omega_l, tau_r, tau_l)
    v, w = body_rates(robot, omega_r, omega_l)
    _, w_dot = body_rates(robot, acc_r, acc_l)
    expected = robot.mass * (v * w + robot.d * w_dot)
    assert lam[0] == pytest.approx(expected, rel=1e-8, abs=1e-9 * (1.0 + abs(expected)))


def test_derivative_is_the_kinematics_and_the_accelerations():
    model = Model(PAPER, Friction())
    s = [1.0, -2.0, 0.7, 3.0, 4.0, 12.0, -3.0]
    v, w = body_rates(PAPER, 12.0, -3.0)
    expected = [v * math.cos(0.7), v * math.sin(0.7), w, 12.0, -3.0,
                *model.wheel_accelerations(12.0, -3.0, 0.2, -0.1)]
    np.testing.assert_allclose(model.derivative(s, 0.2, -0.1), expected, rtol=1e-14)


# --- energy ---------------------------------------------------------------------------------------

def random_state(rng, speed=1.0, yaw_rate=3.0):
    """A state with |v| <= speed and |w| <= yaw_rate (the paper's limits allow 1 m/s and, at that
    speed, 3 rad/s of lateral acceleration)."""
    v, w = rng.uniform(-speed, speed), rng.uniform(-yaw_rate, yaw_rate)
    return v, w, rng.uniform(-3, 3, 3)


def random_robot(rng, wheels):
    return RobotParams(d=rng.uniform(0.002, 0.1), b=rng.uniform(0.05, 0.3), r=rng.uniform(0.02, 0.1),
                       mass=rng.uniform(1.0, 20.0), inertia=rng.uniform(0.005, 0.5),
                       wheel_mass=rng.uniform(0.0, 1.0) if wheels else 0.0,
                       wheel_inertia=rng.uniform(0.0, 1e-3) if wheels else 0.0,
                       wheel_inertia_diameter=rng.uniform(0.0, 1e-3) if wheels else 0.0)


def state_of(robot, v, w, pose):
    return [pose[0], pose[1], pose[2], 0.0, 0.0, (v + robot.b * w) / robot.r,
            (v - robot.b * w) / robot.r]


@pytest.mark.parametrize('seed', range(6))
def test_kinetic_energy_is_conserved_without_torque_and_friction(seed):
    """Zero torque, no friction: T(t) = T(0); relative drift <= 1e-9 over 10 s (RK4 at 1 kHz)."""
    rng = np.random.default_rng(1000 + seed)
    robot = PAPER if seed == 0 else random_robot(rng, wheels=seed % 2 == 0)
    v, w, pose = random_state(rng)
    integ = Integrator(Model(robot), period=0.005, substeps=5)
    s = state_of(robot, v, w, pose)
    t0 = kinetic_energy(robot, s[5], s[6])
    drift = 0.0
    for _ in range(2000):  # 10 s
        s = integ.step(s, 0.0, 0.0)
        drift = max(drift, abs(kinetic_energy(robot, s[5], s[6]) - t0) / t0)
    assert drift <= 1e-9, drift


@SETTINGS
@given(robot=robots(), phi=angles, omega_r=rates, omega_l=rates, tau_r=torques, tau_l=torques)
def test_power_balance_without_friction(robot, phi, omega_r, omega_l, tau_r, tau_l):
    """dT/dt = tau . Theta'. dT/dt along s' is the central difference of the (quadratic)
    independent T, which is exact up to rounding."""
    model = Model(robot)
    s = [0.0, 0.0, phi, 0.0, 0.0, omega_r, omega_l]
    acc = model.derivative(s, tau_r, tau_l)[5:]
    eps = 1e-3
    t_dot = (kinetic_energy(robot, omega_r + eps * acc[0], omega_l + eps * acc[1])
             - kinetic_energy(robot, omega_r - eps * acc[0], omega_l - eps * acc[1])) / (2.0 * eps)
    power = tau_r * omega_r + tau_l * omega_l
    scale = (abs(tau_r * omega_r) + abs(tau_l * omega_l) + 1e-6
             + kinetic_energy(robot, abs(omega_r) + abs(acc[0]), abs(omega_l) + abs(acc[1])))
    assert t_dot == pytest.approx(power, abs=1e-8 * scale)


@SETTINGS
@given(robot=robots(), omega_r=rates, omega_l=rates, tau_r=torques, tau_l=torques,
       coulomb=st.floats(0.0, 0.5), viscous=st.floats(0.0, 0.05), smoothing=st.floats(1e-3, 1.0))
def test_power_balance_with_friction(robot, omega_r, omega_l, tau_r, tau_l, coulomb, viscous,
                                     smoothing):
    """dT/dt = (tau + tau_f) . Theta'."""
    friction = Friction(True, coulomb, viscous, smoothing)
    model = Model(robot, friction)
    acc = model.wheel_accelerations(omega_r, omega_l, tau_r, tau_l)
    eps = 1e-3
    t_dot = (kinetic_energy(robot, omega_r + eps * acc[0], omega_l + eps * acc[1])
             - kinetic_energy(robot, omega_r - eps * acc[0], omega_l - eps * acc[1])) / (2.0 * eps)
    tf_r, tf_l = friction_torque(friction, omega_r), friction_torque(friction, omega_l)
    power = (tau_r + tf_r) * omega_r + (tau_l + tf_l) * omega_l
    scale = (abs(tau_r * omega_r) + abs(tau_l * omega_l) + abs(tf_r * omega_r)
             + abs(tf_l * omega_l) + 1e-6
             + kinetic_energy(robot, abs(omega_r) + abs(acc[0]), abs(omega_l) + abs(acc[1])))
    assert t_dot == pytest.approx(power, abs=1e-8 * scale)


def test_energy_balance_along_an_integrated_run_with_friction():
    """T(t) - T(0) = integral of (tau + tau_f) . Theta' dt, integrated alongside (trapezoid on the
    1 kHz substeps), for piecewise-constant torques."""
    robot = RobotParams(wheel_mass=0.3, wheel_inertia=2e-4, wheel_inertia_diameter=1e-4)
    friction = Friction(True, 0.01, 0.0005, 0.01)
    model = Model(robot, friction)
    rng = np.random.default_rng(7)
    s = state_of(robot, 0.4, -1.0, (0.0, 0.0, 0.3))
    t0 = kinetic_energy(robot, s[5], s[6])
    work, h = 0.0, 1e-4
    for _ in range(40):                                   # 40 periods of 50 ms
        tau = rng.uniform(-0.05, 0.05, 2)

        def power(state):
            return sum((tau[i] + friction_torque(friction, state[5 + i])) * state[5 + i]
                       for i in range(2))
        for _ in range(500):
            p0 = power(s)
            s = model.rk4(s, tau[0], tau[1], h)
            work += 0.5 * h * (p0 + power(s))
    t1 = kinetic_energy(robot, s[5], s[6])
    assert t1 - t0 == pytest.approx(work, rel=1e-5, abs=1e-9)


# --- no lateral slip -----------------------------------------------------------------------------

@pytest.mark.parametrize('seed', range(4))
def test_axle_never_slips_sideways_along_integrated_runs(seed):
    """Along RK4 runs with random piecewise-constant torques and friction: the velocity of P_o has
    no component along h_perp (checked on the state derivative and on central differences of the
    integrated positions), and A(q) q' = 0 with q' = S Theta' equal to the velocity of P_c
    obtained by differencing P_c = P_o + d h."""
    rng = np.random.default_rng(seed)
    robot = random_robot(rng, wheels=seed % 2 == 1)
    model = Model(robot, Friction())
    h = 1e-4
    s = state_of(robot, *random_state(rng))
    traj = [s]
    for _ in range(20):
        tau = rng.uniform(-0.3, 0.3, 2)
        for _ in range(100):
            s = model.rk4(s, tau[0], tau[1], h)
            traj.append(s)
    traj = np.array(traj)
    for st_ in traj[::50]:
        der = model.derivative(list(st_), 0.1, -0.1)
        lateral = -math.sin(st_[2]) * der[0] + math.cos(st_[2]) * der[1]
        assert abs(lateral) <= 1e-14 * (1.0 + abs(der[0]) + abs(der[1]))
    # central differences of the integrated trajectory (within one torque segment each)
    worst_lat, worst_aq = 0.0, 0.0
    for k in range(2, len(traj) - 2):
        if k % 100 in (0, 1, 99):
            continue  # the torque changes at multiples of 100: differences straddle a kink
        prev, cur, nxt = traj[k - 1], traj[k], traj[k + 1]
        vel = (nxt[:2] - prev[:2]) / (2 * h)
        phi = cur[2]
        worst_lat = max(worst_lat, abs(-math.sin(phi) * vel[0] + math.cos(phi) * vel[1]))
        pc = lambda x: np.array([x[0] + robot.d * math.cos(x[2]), x[1] + robot.d * math.sin(x[2])])
        qd = np.concatenate([(pc(nxt) - pc(prev)) / (2 * h), (nxt[3:5] - prev[3:5]) / (2 * h)])
        worst_aq = max(worst_aq, np.abs(constraint_matrix(robot, phi) @ qd).max())
        np.testing.assert_allclose(qd, kinematic_matrix(robot, phi) @ cur[5:7], atol=1e-5)
    assert worst_lat < 1e-6
    assert worst_aq < 1e-6
    # the third constraint is holonomic: phi - c (theta_r - theta_l) stays at its initial value
    drift = traj[:, 2] - robot.c * (traj[:, 3] - traj[:, 4]) - traj[0, 2]
    assert np.abs(drift).max() < 1e-12


# --- friction ---------------------------------------------------------------------------------------

@given(coulomb=st.floats(0.0, 1.0), viscous=st.floats(0.0, 0.1), smoothing=st.floats(1e-4, 1.0),
       omega=st.floats(-1e3, 1e3, allow_nan=False))
def test_coulomb_friction_is_zero_at_rest_odd_bounded_and_dissipative(coulomb, viscous, smoothing,
                                                                     omega):
    full = Friction(True, coulomb, viscous, smoothing)
    dry = Friction(True, coulomb, 0.0, smoothing)
    assert full.torque(0.0) == 0.0
    assert full.torque(-omega) == -full.torque(omega)
    assert abs(dry.torque(omega)) <= coulomb
    assert full.torque(omega) * omega <= 0.0
    assert full.torque(omega) == pytest.approx(friction_torque(full, omega), rel=1e-14, abs=1e-300)
    assert Friction(False, coulomb, viscous, smoothing).torque(omega) == 0.0
    assert NO_FRICTION.torque(omega) == 0.0


def test_coulomb_friction_tends_to_its_level_away_from_zero():
    f = Friction(True, 0.01, 0.0, 0.01)
    assert f.torque(1.0) == pytest.approx(-0.01, rel=1e-12)      # 100 smoothings: tanh = 1
    assert f.torque(0.01) == pytest.approx(-0.01 * math.tanh(1.0), rel=1e-12)


def test_robot_at_rest_with_zero_torque_stays_at_rest():
    integ = Integrator(Model(PAPER, Friction()), 0.005, 5)
    s = initial_state(1.0, 2.0, 0.5)
    for _ in range(2000):
        s = integ.step(s, 0.0, 0.0)
    np.testing.assert_array_equal(s, initial_state(1.0, 2.0, 0.5))


def test_energy_decreases_with_friction_and_zero_torque():
    model = Model(PAPER, Friction())
    s = state_of(PAPER, 0.8, 1.5, (0, 0, 0))
    energies = []
    for _ in range(400):
        s = model.rk4(s, 0.0, 0.0, 1e-3)
        energies.append(kinetic_energy(PAPER, s[5], s[6]))
    assert all(b <= a for a, b in zip(energies, energies[1:]))


# --- integration ---------------------------------------------------------------------------------

def test_rk4_is_fourth_order():
    """Errors at t = 1 s against a tight DOP853 solution of the same right-hand side: halving h
    divides the error by ~16."""
    robot = RobotParams(d=0.05, wheel_mass=0.2, wheel_inertia=1e-4)
    model = Model(robot, Friction(True, 0.0, 0.002, 1.0))   # smooth: viscous only
    s0 = state_of(robot, 0.5, 2.0, (0.0, 0.0, 0.2))
    tau = (0.05, -0.03)
    ref = solve_ivp(lambda t, y: model.derivative(y, *tau), (0.0, 1.0), s0, method='DOP853',
                    rtol=1e-13, atol=1e-13).y[:, -1]
    errors = []
    for n in (25, 50, 100, 200):
        s = list(s0)
        for _ in range(n):
            s = model.rk4(s, *tau, 1.0 / n)
        errors.append(np.abs(np.array(s) - ref).max())
    ratios = [a / b for a, b in zip(errors, errors[1:])]
    for ratio in ratios:
        assert 14.0 < ratio < 18.0, (errors, ratios)


def test_integrator_holds_the_torque_over_the_period():
    """One control period of n substeps = n RK4 steps of h = T / n with the same torque, and it
    agrees with the exact solution of the held-torque ODE."""
    model = Model(PAPER, Friction())
    integ = Integrator(model, 0.005, 5)
    s0 = state_of(PAPER, 0.3, 0.5, (0.1, 0.2, 0.3))
    s = list(s0)
    for _ in range(5):
        s = model.rk4(s, 0.02, 0.01, 0.001)
    np.testing.assert_array_equal(integ.step(s0, 0.02, 0.01), np.array(s))
    exact = solve_ivp(lambda t, y: model.derivative(y, 0.02, 0.01), (0.0, 0.005), s0,
                      method='DOP853', rtol=1e-12, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(integ.step(s0, 0.02, 0.01), exact, atol=1e-9)
    with pytest.raises(ValueError):
        Integrator(model, 0.005, 0)


def test_odom_fields_are_pose_and_body_twist():
    s = [1.0, 2.0, 2.5, 0.0, 0.0, 10.0, 4.0]
    x, y, qx, qy, qz, qw, v, w = odom_fields(PAPER, s)
    v_ref, w_ref = body_rates(PAPER, 10.0, 4.0)
    assert (x, y) == (1.0, 2.0)
    assert (qx, qy) == (0.0, 0.0)
    assert math.atan2(2 * qw * qz, 1 - 2 * qz * qz) == pytest.approx(2.5, abs=1e-15)
    assert v == pytest.approx(v_ref, rel=1e-15) and w == pytest.approx(w_ref, rel=1e-15)
