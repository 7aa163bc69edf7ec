"""Controllers 1 and 2 (wmr_controllers.controllers) against expectations derived here.

Everything expected is computed in this file from the kinematics of P_c = P_o + d h
(h = (cos phi, sin phi), h_perp = (-sin phi, cos phi), v the forward speed of P_o, w the yaw rate):

    p_c'  = v h + d w h_perp
    p_c'' = v' h + v w h_perp + d w' h_perp - d w^2 h
    eta'' = v',  phi'' = w'

and the outer loop nu = y_r'' - K_d e' - K_p e with e = y - y_r. The plant is the model of
wmr_dynamics_sim (checked against two independent derivations in its own tests); its wheel
accelerations are mapped to (v', w') here with v = r (omega_r + omega_l)/2, w = r (omega_r -
omega_l)/(2 b).
"""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wmr_common.conventions import Measurement, Reference, wrap_angle
from wmr_common.shared import Limits, RobotParams
from wmr_common.params import ConfigError
from wmr_controllers.controllers import HeadingController, PositionController
from wmr_controllers.registry import controller_class, controller_values, make_controller, register
from wmr_dynamics_sim.model import NO_FRICTION, Integrator, Model, kinematic_matrix, odom_fields

PAPER = RobotParams()
NO_LIMITS = Limits(max_speed=1e9, max_lateral_accel=1e9, max_angular_accel=1e9)
SETTINGS = settings(deadline=None, max_examples=200, suppress_health_check=[HealthCheck.too_slow])


# --- independent kinematics and outer loops ----------------------------------------------------------

def wheel_state(robot, v, w):
    """(omega_r, omega_l) with v + b w = r omega_r and v - b w = r omega_l."""
    return (v + robot.b * w) / robot.r, (v - robot.b * w) / robot.r


def body(robot, omega_r, omega_l):
    return robot.r * (omega_r + omega_l) / 2.0, robot.r * (omega_r - omega_l) / (2.0 * robot.b)


def state(robot, x, y, phi, v, w):
    """Model state with P_o = (x, y)."""
    return np.array([x, y, phi, 0.0, 0.0, *wheel_state(robot, v, w)])


def centre(robot, s):
    """P_c, p_c' of state s."""
    phi = s[2]
    v, w = body(robot, s[5], s[6])
    h, hp = np.array([math.cos(phi), math.sin(phi)]), np.array([-math.sin(phi), math.cos(phi)])
    return s[:2] + robot.d * h, v * h + robot.d * w * hp


def output_accelerations(robot, s, tau, friction=NO_FRICTION):
    """(p_c'', eta'', phi'') of the plant in state s under torques tau."""
    phi = s[2]
    v, w = body(robot, s[5], s[6])
    acc = Model(robot, friction).wheel_accelerations(s[5], s[6], tau[0], tau[1])
    v_dot, w_dot = body(robot, acc[0], acc[1])
    h, hp = np.array([math.cos(phi), math.sin(phi)]), np.array([-math.sin(phi), math.cos(phi)])
    p_ddot = v_dot * h + v * w * hp + robot.d * w_dot * hp - robot.d * w * w * h
    return p_ddot, v_dot, w_dot


def nu_position(robot, s, ref, kp, kd):
    """nu of Controller 1: a_r - K_d (p_c' - v_r) - K_p (p_c - p_r), per axis."""
    p, p_dot = centre(robot, s)
    e = p - np.array([ref.x, ref.y])
    e_dot = p_dot - np.array([ref.vx, ref.vy])
    return np.array([ref.ax, ref.ay]) - np.array(kd) * e_dot - np.array(kp) * e


def heading_errors(robot, s, ref):
    """Controller 2's errors as documented: e_eta = (p_c - p_r) . h, e_eta' = v - p_r' . h,
    e_phi = wrap(phi - phi_r), e_phi' = w - phi_r'."""
    phi = s[2]
    v, w = body(robot, s[5], s[6])
    h = np.array([math.cos(phi), math.sin(phi)])
    p, _ = centre(robot, s)
    return ((p - np.array([ref.x, ref.y])) @ h, v - np.array([ref.vx, ref.vy]) @ h,
            wrap_angle(phi - ref.yaw), w - ref.yaw_rate)


def nu_heading(robot, s, ref, kp, kd):
    phi = s[2]
    h = np.array([math.cos(phi), math.sin(phi)])
    e = heading_errors(robot, s, ref)
    return np.array([np.array([ref.ax, ref.ay]) @ h - kd[0] * e[1] - kp[0] * e[0],
                     ref.yaw_accel - kd[1] * e[3] - kp[1] * e[2]])


def measure(robot, s, t=0.0):
    """What the controller reads: /odom of state s."""
    return Measurement.as_received(t, odom_fields(robot, s))


def lyapunov_p(kp, kd):
    """Closed-form P of A^T P + P A = -I, A = [[0, 1], [-kp, -kd]]."""
    p12 = 1.0 / (2.0 * kp)
    p22 = (1.0 + kp) / (2.0 * kp * kd)
    p11 = kp * p22 + kd * p12
    return np.array([[p11, p12], [p12, p22]])


def critically_damped(e0, e0_dot, wn, t):
    return (e0 + (e0_dot + wn * e0) * t) * np.exp(-wn * t)


def run(controller, robot, ref_at, s0, period, steps, substeps=1, friction=NO_FRICTION):
    """Closed loop: controller on /odom, RK4 under ZOH. Returns times, states, references."""
    integ = Integrator(Model(robot, friction), period, substeps)
    s, states, refs, times = np.array(s0, dtype=float), [], [], []
    for k in range(steps + 1):
        t = k * period
        ref = ref_at(t)
        states.append(s)
        refs.append(ref)
        times.append(t)
        if k < steps:
            s = integ.step(s, *controller.torques(measure(robot, s, t), ref))
    return np.array(times), states, refs


def line_reference(start, heading, speed):
    """P_c reference moving from ``start`` along ``heading`` at signed ``speed``."""
    ux, uy = math.cos(heading), math.sin(heading)

    def at(t):
        return Reference(start[0] + speed * t * ux, start[1] + speed * t * uy, heading,
                         speed * ux, speed * uy, 0.0, 0.0, 0.0, 0.0, stamp=t, progress=t)
    return at


def circle_reference(radius, speed):
    """Counter-clockwise circle through the origin heading +x: p_r = R (sin a, 1 - cos a)."""
    def at(t):
        a = speed * t / radius
        return Reference(radius * math.sin(a), radius * (1.0 - math.cos(a)), wrap_angle(a),
                         speed * math.cos(a), speed * math.sin(a), speed / radius,
                         -speed ** 2 / radius * math.sin(a), speed ** 2 / radius * math.cos(a),
                         0.0, stamp=t, progress=t)
    return at


# --- strategies ------------------------------------------------------------------------------------

finite = lambda lo, hi: st.floats(lo, hi, allow_nan=False, allow_infinity=False)
robots = st.builds(RobotParams, d=finite(0.005, 0.2), b=finite(0.05, 0.3), r=finite(0.02, 0.1),
                   mass=finite(1.0, 20.0), inertia=finite(0.005, 0.5),
                   wheel_mass=finite(0.0, 1.0), wheel_inertia=finite(0.0, 1e-3),
                   wheel_inertia_diameter=finite(0.0, 1e-3))
references = st.builds(Reference, stamp=st.just(0.0), x=finite(-5, 5), y=finite(-5, 5),
                       yaw=finite(-3.1, 3.1), vx=finite(-1, 1), vy=finite(-1, 1),
                       yaw_rate=finite(-3, 3), ax=finite(-3, 3), ay=finite(-3, 3),
                       yaw_accel=finite(-3, 3), progress=st.just(0.0))
gains = st.tuples(finite(0.5, 50.0), finite(0.5, 50.0))


@st.composite
def states(draw, robot):
    return state(robot, draw(finite(-5, 5)), draw(finite(-5, 5)), draw(finite(-3.1, 3.1)),
                 draw(finite(-1.5, 1.5)), draw(finite(-4, 4)))


# --- y'' = nu on the exact model ---------------------------------------------------------------------

@SETTINGS
@given(data=st.data(), robot=robots, ref=references, kp=gains, kd=gains)
def test_controller_1_gives_the_output_acceleration_nu(data, robot, ref, kp, kd):
    s = data.draw(states(robot))
    ctrl = PositionController(robot, NO_LIMITS, kp, kd, 0.005)
    tau = ctrl.torques(measure(robot, s), ref)
    assert all(math.isfinite(x) for x in tau)
    p_ddot, _, _ = output_accelerations(robot, s, tau)
    nu = nu_position(robot, s, ref, kp, kd)
    np.testing.assert_allclose(p_ddot, nu, rtol=1e-8, atol=1e-9 * (1.0 + np.abs(nu).max()))


@SETTINGS
@given(data=st.data(), robot=robots, ref=references, kp=gains, kd=gains)
def test_controller_2_gives_the_output_acceleration_nu(data, robot, ref, kp, kd):
    s = data.draw(states(robot))
    ctrl = HeadingController(robot, NO_LIMITS, kp, kd, 0.005)
    tau = ctrl.torques(measure(robot, s), ref)
    _, eta_ddot, phi_ddot = output_accelerations(robot, s, tau)
    nu = nu_heading(robot, s, ref, kp, kd)
    np.testing.assert_allclose([eta_ddot, phi_ddot], nu, rtol=1e-8,
                               atol=1e-9 * (1.0 + np.abs(nu).max()))


@SETTINGS
@given(data=st.data(), robot=robots, ref=references)
def test_errors_are_those_of_section_4_1(data, robot, ref):
    """e_1 = (x_c - x_r, x_c' - x_r', y_c - y_r, y_c' - y_r'), e_2 as documented."""
    s = data.draw(states(robot))
    m = measure(robot, s)
    p, p_dot = centre(robot, s)
    e1 = PositionController(robot, NO_LIMITS, (16, 16), (8, 8), 0.005).errors(m, ref)
    np.testing.assert_allclose(e1, [p[0] - ref.x, p_dot[0] - ref.vx, p[1] - ref.y, p_dot[1] - ref.vy],
                               rtol=1e-12, atol=1e-12)
    e2 = HeadingController(robot, NO_LIMITS, (16, 25), (8, 10), 0.005).errors(m, ref)
    expected = heading_errors(robot, s, ref)
    np.testing.assert_allclose(e2[:2] + e2[3:], expected[:2] + expected[3:], rtol=1e-12, atol=1e-12)
    assert math.cos(e2[2]) == pytest.approx(math.cos(expected[2]), abs=1e-12)
    assert math.sin(e2[2]) == pytest.approx(math.sin(expected[2]), abs=1e-12)


@settings(deadline=None, max_examples=100)
@given(data=st.data(), robot=robots, ref=references)
def test_error_rates_are_the_time_derivatives_of_the_errors(data, robot, ref):
    """Controller 1: e' is d/dt e exactly. Controller 2: e_phi' = d/dt e_phi, but the eta error
    (p_c - p_r) . h is measured along the turning heading, so
        d/dt e_eta = e_eta' + w (p_c - p_r) . h_perp
    (the code's e_eta' omits the last term; it vanishes when w = 0 or the lateral error is zero).
    Differentiated here by central differences along the exact motion of robot and reference."""
    s = data.draw(states(robot))
    dt = 1e-6
    model = Model(robot)

    def shifted(sign):
        der = np.array(model.derivative(s, 0.0, 0.0))
        # positions and heading to first order are enough for a central difference of a
        # function of (pose, rates) with the rates held: second-order terms cancel
        s2 = s.copy()
        s2[:3] = s[:3] + sign * dt * der[:3]
        r2 = Reference(ref.x + sign * dt * ref.vx, ref.y + sign * dt * ref.vy,
                       ref.yaw + sign * dt * ref.yaw_rate, ref.vx, ref.vy, ref.yaw_rate, ref.ax,
                       ref.ay, ref.yaw_accel, stamp=0.0, progress=0.0)
        return s2, r2

    (s_m, r_m), (s_p, r_p) = shifted(-1), shifted(+1)
    c1 = PositionController(robot, NO_LIMITS, (16, 16), (8, 8), 0.005)
    e_m, e_p, e = (c1.errors(measure(robot, x), r) for x, r in ((s_m, r_m), (s_p, r_p), (s, ref)))
    # with the rates held, d/dt of the position error is exact; the velocity error changes only
    # through the rates (held), so compare the position channels
    assert (e_p[0] - e_m[0]) / (2 * dt) == pytest.approx(e[1], abs=1e-5)
    assert (e_p[2] - e_m[2]) / (2 * dt) == pytest.approx(e[3], abs=1e-5)
    c2 = HeadingController(robot, NO_LIMITS, (16, 25), (8, 10), 0.005)
    f_m, f_p, f = (c2.errors(measure(robot, x), r) for x, r in ((s_m, r_m), (s_p, r_p), (s, ref)))
    v, w = body(robot, s[5], s[6])
    phi = s[2]
    p, _ = centre(robot, s)
    lateral = (p - np.array([ref.x, ref.y])) @ np.array([-math.sin(phi), math.cos(phi)])
    assert (f_p[0] - f_m[0]) / (2 * dt) == pytest.approx(f[1] + w * lateral, abs=1e-5)
    assert wrap_angle(f_p[2] - f_m[2]) / (2 * dt) == pytest.approx(f[3], abs=1e-5)


# --- linear closed-loop error responses ------------------------------------------------------------

def position_error_deviation(period, ref_at, s0, duration=3.0):
    """Largest deviation of Controller 1's errors from the critically damped closed form
    (K_p = 16, K_d = 8: e'' + 8 e' + 16 e = 0, w_n = 4), relative to the initial error."""
    robot = PAPER
    ctrl = PositionController(robot, NO_LIMITS, (16.0, 16.0), (8.0, 8.0), period)
    times, sts, refs = run(ctrl, robot, ref_at, s0, period, round(duration / period))
    errs = np.array([ctrl.errors(measure(robot, s_), r) for s_, r in zip(sts, refs)])
    dev = 0.0
    for ch in (0, 2):
        expected = critically_damped(errs[0, ch], errs[0, ch + 1], 4.0, times)
        dev = max(dev, np.abs(errs[:, ch] - expected).max())
    return dev / np.abs(errs[0, [0, 2]]).max(), errs


@pytest.mark.parametrize('case', ['line', 'circle'])
def test_controller_1_errors_follow_the_linear_closed_loop(case):
    if case == 'line':
        ref_at = line_reference((0.0, 0.0), 0.3, 0.5)
        s0 = state(PAPER, -0.1, 0.08, 0.25, 0.0, 0.0)   # behind and beside, at rest
    else:
        ref_at = circle_reference(2.0, 0.5)
        s0 = state(PAPER, -0.06, -0.05, 0.1, 0.3, 0.0)
    dev_fine, errs = position_error_deviation(0.001, ref_at, s0)
    dev_coarse, _ = position_error_deviation(0.002, ref_at, s0)
    # the ZOH closed loop converges to the continuous one: deviation O(T), ~halved with T
    assert dev_fine < 1e-2
    assert 1.6 < dev_coarse / dev_fine < 2.4
    assert np.abs(errs[-1]).max() < 1e-3 * np.abs(errs[0]).max()


def test_controller_2_heading_error_follows_the_linear_closed_loop():
    """Turn on the spot toward a held reference: e_phi'' + 10 e_phi' + 25 e_phi = 0 (w_n = 5)."""
    robot = PAPER
    for period in (0.001, 0.002):
        ctrl = HeadingController(robot, NO_LIMITS, (16.0, 25.0), (8.0, 10.0), period)
        s0 = state(robot, 0.0, 0.0, 0.0, 0.0, 0.0)
        held = Reference(robot.d, 0.0, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, stamp=0.0, progress=0.0)
        times, sts, refs = run(ctrl, robot, lambda t: held, s0, period, round(3.0 / period))
        e_phi = np.array([wrap_angle(s_[2] - 1.2) for s_ in sts])
        dev = np.abs(e_phi - critically_damped(-1.2, 0.0, 5.0, times)).max() / 1.2
        if period == 0.001:
            dev_fine = dev
    assert dev_fine < 1e-2
    assert 1.6 < dev / dev_fine < 2.4
    # it turned on the spot: P_o stayed put up to the small drift the eta loop corrects
    assert np.hypot(*sts[-1][:2]) < 0.02


def test_controller_2_eta_error_follows_the_linear_closed_loop():
    """Straight reference along the heading: e_eta'' + 8 e_eta' + 16 e_eta = 0 (w_n = 4)."""
    robot = PAPER
    devs = []
    for period in (0.001, 0.002):
        ctrl = HeadingController(robot, NO_LIMITS, (16.0, 25.0), (8.0, 10.0), period)
        ref_at = line_reference((robot.d + 0.2, 0.0), 0.0, 0.5)
        s0 = state(robot, 0.0, 0.0, 0.0, 0.0, 0.0)
        times, sts, refs = run(ctrl, robot, ref_at, s0, period, round(3.0 / period))
        e_eta = np.array([heading_errors(robot, s_, r)[0] for s_, r in zip(sts, refs)])
        devs.append(np.abs(e_eta - critically_damped(-0.2, -0.5, 4.0, times)).max() / 0.2)
    assert devs[0] < 1e-2
    assert 1.6 < devs[1] / devs[0] < 2.4


# --- Lyapunov functions ------------------------------------------------------------------------------

@SETTINGS
@given(data=st.data(), robot=robots, ref=references, kp=gains, kd=gains)
def test_quadratic_lyapunov_derivative_is_minus_e_squared(data, robot, ref, kp, kd):
    """d/dt (e^T P e) = -e^T e at every instant where y'' = nu (Q = I), for both controllers, with
    e'' = y'' - y_r'' from the plant's accelerations and P in closed form."""
    s = data.draw(states(robot))
    p = np.zeros((4, 4))
    for i in range(2):
        p[2 * i:2 * i + 2, 2 * i:2 * i + 2] = lyapunov_p(kp[i], kd[i])
    ctrl1 = PositionController(robot, NO_LIMITS, kp, kd, 0.005)
    m = measure(robot, s)
    e = np.array(ctrl1.errors(m, ref))
    p_ddot, _, _ = output_accelerations(robot, s, ctrl1.torques(m, ref))
    e_dot = np.array([e[1], p_ddot[0] - ref.ax, e[3], p_ddot[1] - ref.ay])
    v_dot = 2.0 * e @ p @ e_dot
    assert v_dot == pytest.approx(-e @ e, rel=1e-6, abs=1e-7 * (1 + e @ p @ e))

    ctrl2 = HeadingController(robot, NO_LIMITS, kp, kd, 0.005)
    e = np.array(heading_errors(robot, s, ref))
    _, eta_ddot, phi_ddot = output_accelerations(robot, s, ctrl2.torques(m, ref))
    h = np.array([math.cos(s[2]), math.sin(s[2])])
    e_dot = np.array([e[1], eta_ddot - np.array([ref.ax, ref.ay]) @ h, e[3], phi_ddot - ref.yaw_accel])
    v_dot = 2.0 * e @ p @ e_dot
    assert v_dot == pytest.approx(-e @ e, rel=1e-6, abs=1e-7 * (1 + e @ p @ e))


def quadratic_along(ctrl, robot, sts, refs, kp, kd):
    p = np.zeros((4, 4))
    for i in range(2):
        p[2 * i:2 * i + 2, 2 * i:2 * i + 2] = lyapunov_p(kp[i], kd[i])
    values = []
    for s_, r in zip(sts, refs):
        e = np.array(ctrl.errors(measure(robot, s_), r))
        values.append(e @ p @ e)
    return np.array(values)


@pytest.mark.parametrize('case', ['line', 'circle'])
def test_controller_1_quadratic_lyapunov_is_non_increasing(case):
    robot, period = PAPER, 0.005
    ref_at = line_reference((0, 0), 0.0, 1.0) if case == 'line' else circle_reference(2.0, 0.8)
    s0 = state(robot, -0.05, 0.05, 0.2, 0.0, 0.0)
    ctrl = PositionController(robot, NO_LIMITS, (16, 16), (8, 8), period)
    times, sts, refs = run(ctrl, robot, ref_at, s0, period, 1000, substeps=5)
    values = quadratic_along(ctrl, robot, sts, refs, (16, 16), (8, 8))
    assert np.all(np.diff(values) <= 1e-12 * values[0])
    assert values[-1] < 1e-6 * values[0]
    # the controller's V_1 is this plus V~_1 = 1 - cos(phi - phi_r)
    for s_, r, vq in list(zip(sts, refs, values))[::100]:
        assert ctrl.lyapunov(measure(robot, s_), r) == pytest.approx(
            vq + 1.0 - math.cos(s_[2] - r.yaw), rel=1e-9, abs=1e-15)


def test_controller_2_quadratic_lyapunov_is_non_increasing_turning_on_the_spot():
    robot, period = PAPER, 0.005
    held = Reference(0.03, 0.02, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, stamp=0.0, progress=0.0)
    s0 = state(robot, 0.0, 0.0, 0.0, 0.0, 0.0)
    ctrl = HeadingController(robot, NO_LIMITS, (16, 25), (8, 10), period)
    times, sts, refs = run(ctrl, robot, lambda t: held, s0, period, 600, substeps=5)
    values = quadratic_along(ctrl, robot, sts, refs, (16, 25), (8, 10))
    assert np.all(np.diff(values) <= 1e-12 * values[0])
    assert values[-1] < 1e-6 * values[0]
    for s_, r, vq in list(zip(sts, refs, values))[::100]:
        p_c, _ = centre(robot, s_)
        v_tilde = 0.5 * ((p_c[0] - r.x) ** 2 + (p_c[1] - r.y) ** 2)
        assert ctrl.lyapunov(measure(robot, s_), r) == pytest.approx(vq + v_tilde, rel=1e-9)


# --- the internal dynamics of Controller 1 ------------------------------------------------------------

def internal_dynamics_run(robot, speed, psi0, period, duration):
    """P_c starts on a straight reference along +x (phi_r = 0) moving at signed ``speed``, with the
    velocity that tracks it exactly (v h + d w h_perp = u (1, 0)): v = u cos psi0,
    w = -u sin psi0 / d. Returns times and the heading error psi = phi - phi_r."""
    v0, w0 = speed * math.cos(psi0), -speed * math.sin(psi0) / robot.d
    s0 = state(robot, -robot.d * math.cos(psi0), -robot.d * math.sin(psi0), psi0, v0, w0)
    ctrl = PositionController(robot, NO_LIMITS, (16, 16), (8, 8), period)
    times, sts, refs = run(ctrl, robot, line_reference((0.0, 0.0), 0.0, speed), s0, period,
                           round(duration / period))
    errs = np.array([ctrl.errors(measure(robot, s_), r) for s_, r in zip(sts, refs)])
    return times, np.array([wrap_angle(s_[2]) for s_ in sts]), errs


@pytest.mark.parametrize('speed', [0.5, -0.5])
def test_controller_1_internal_dynamics_match_the_closed_form(speed):
    """With P_c on the line, psi' = w = -(u/d) sin psi, so tan(psi/2) = tan(psi0/2) exp(-u t / d):
    psi -> 0 driving forward (u > 0), psi -> pi (the robot turns round) driving backward."""
    robot = RobotParams(d=0.1)
    psi0 = 0.2
    times, psi, errs = internal_dynamics_run(robot, speed, psi0, 0.001, 2.0)
    expected = 2.0 * np.arctan(math.tan(psi0 / 2.0) * np.exp(-speed * times / robot.d))
    assert np.abs(psi - expected).max() < 5e-3
    assert np.abs(errs).max() < 1e-3      # the output stayed on the reference throughout


def test_controller_1_heading_is_stable_forward_and_unstable_backward():
    """The paper's claim (Yun & Yamamoto [19]) with Table 2's d = 1 cm, from 0.05 rad of error."""
    times, psi_fwd, errs = internal_dynamics_run(PAPER, 0.5, 0.05, 0.0005, 1.0)
    # psi follows the closed form, up to what the small ZOH tracking errors (O(T)) induce
    bound = 2.0 * np.arctan(math.tan(0.025) * np.exp(-0.5 * times / PAPER.d))
    assert np.all(np.abs(psi_fwd) <= bound + 1e-3)
    assert np.abs(psi_fwd[times >= 0.5]).max() < 1e-4
    times, psi_bwd, _ = internal_dynamics_run(PAPER, -0.5, 0.05, 0.0005, 1.0)
    assert abs(psi_bwd[-1]) > 3.0              # diverged from phi_r = 0 to the reversed heading
    assert abs(wrap_angle(psi_bwd[-1] - math.pi)) < 1e-3


# --- the decoupling matrices -------------------------------------------------------------------------

@given(robot=robots, phi=finite(-10, 10))
def test_phi_1_determinant(robot, phi):
    phi_1 = kinematic_matrix(robot, phi)[:2]
    expected = -2.0 * robot.c ** 2 * robot.b * robot.d
    assert np.linalg.det(phi_1) == pytest.approx(expected, rel=1e-9)


@given(phi=finite(-10, 10))
def test_phi_1_is_singular_without_offset(phi):
    robot = RobotParams(d=0.0)
    phi_1 = kinematic_matrix(robot, phi)[:2]
    assert abs(np.linalg.det(phi_1)) < 1e-17
    assert np.linalg.matrix_rank(phi_1, tol=1e-12) == 1
    # both columns are c b h: only motion along the heading, no lateral acceleration of P_o
    h = np.array([math.cos(phi), math.sin(phi)])
    np.testing.assert_allclose(phi_1, robot.c * robot.b * np.outer(h, [1.0, 1.0]), atol=1e-16)


def test_torques_grow_as_one_over_d_for_a_lateral_demand():
    """A lateral acceleration a of P_c at rest needs w' = a / d, hence torques ~ 1/d: finite for
    d > 0 and unbounded as d -> 0 (Phi_1 singular)."""
    ref = Reference(0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, stamp=0.0, progress=0.0)
    norms = []
    for d in (0.04, 0.02, 0.01, 0.005):
        robot = RobotParams(d=d)
        s = state(robot, -d, 0.0, 0.0, 0.0, 0.0)              # P_c at the origin, at rest
        tau = PositionController(robot, NO_LIMITS, (16, 16), (8, 8), 0.005).torques(
            measure(robot, s), ref)
        assert all(math.isfinite(x) for x in tau)
        # the differential torque gives N = I_o w' with w' = 1.6 / d (nu = 16 * 0.1 laterally)
        i_o = robot.inertia + robot.mass * d * d
        n = robot.b * (tau[0] - tau[1]) / robot.r
        assert n == pytest.approx(i_o * 1.6 / d, rel=1e-9)
        norms.append(abs(tau[0] - tau[1]) * d)
    # |tau_r - tau_l| d -> 1.6 (J_c + M_c d^2) r / b: ~1/d growth once M_c d^2 << J_c
    assert norms[-1] == pytest.approx(1.6 * PAPER.inertia * PAPER.r / PAPER.b, rel=0.02)


def test_phi_2_is_constant_and_regular():
    """Phi_2 of eq. (11): eta' = r/2 (theta_r' + theta_l'), phi' = c (theta_r' - theta_l')."""
    robot = PAPER
    ctrl = HeadingController(robot, NO_LIMITS, (16, 25), (8, 10), 0.005)
    phi_2 = np.array([[robot.r / 2, robot.r / 2], [robot.c, -robot.c]])
    from wmr_controllers.core import CP_J
    np.testing.assert_allclose(ctrl.params[CP_J:CP_J + 4].reshape(2, 2), phi_2, rtol=1e-15)
    assert np.linalg.det(phi_2) == pytest.approx(-robot.r * robot.c, rel=1e-12)


def test_the_registry_builds_each_kind_from_its_validated_values():
    shared = {'control_period': 0.005, 'robot.d': 0.02}
    for kind, cls in (('position', PositionController), ('heading', HeadingController)):
        values = controller_values({**shared, 'kind': kind, 'kp': [1.0, 2.0], 'kd': [3.0, 4.0]})
        ctrl = make_controller(values)
        assert type(ctrl) is cls
        assert (ctrl.kp, ctrl.kd, ctrl.period, ctrl.robot.d) == ((1.0, 2.0), (3.0, 4.0), 0.005, 0.02)
        assert ctrl.compensation  # the schema's default
    with pytest.raises(ConfigError, match="'kind'.*must be one of heading, (\\w+, )*position"):
        controller_values({'kind': 'pid'})
    with pytest.raises(ConfigError, match="'kind'.*required"):
        controller_values({'kp': [1.0, 1.0]})
    with pytest.raises(ConfigError, match="'kpp'.*unknown parameter"):
        controller_values({'kind': 'position', 'kpp': [1.0, 1.0]})


def test_a_kind_is_registered_once_under_a_valid_name():
    class Twice(PositionController):
        kind = 'position'

    class Unnamed(PositionController):
        kind = 'not a name'

    with pytest.raises(ValueError, match='already registered'):
        register(Twice)
    with pytest.raises(ValueError, match='not a valid name'):
        register(Unnamed)
    assert controller_class('position') is PositionController


# --- the second-order disturbance observer (disturbance_bandwidth) ----------------------------------
def observer_row(robot, bandwidth, period=1e-3, gain=1.0):
    from wmr_controllers import core
    return core.controller_params(robot, Limits(), period, gain=gain, bandwidth=bandwidth)


def test_second_order_observer_error_has_both_poles_at_exp_minus_bandwidth_t():
    """A constant unmodelled acceleration a along the heading (no torque, no turning: the
    nominal acceleration is zero): the estimate's error delta_k = a - d_k obeys
    delta_k+2 - 2 p delta_k+1 + p^2 delta_k = 0 with p = exp(-bandwidth T) (the design's double
    pole, docs/derivation.md), and the estimate reaches a."""
    from wmr_controllers import core
    robot, period, bandwidth, a = RobotParams(), 1e-3, 200.0, 0.7
    cp = observer_row(robot, bandwidth, period)
    o = np.zeros(core.O_SIZE)
    errors = []
    for k in range(400):
        rate = (0.2 + a * k * period) / robot.r  # v = r omega_wheel, both wheels alike
        core.observe(cp, o, k * period, rate, rate, 0.0, 0.0)
        errors.append(a - o[core.O_EV])
    p = math.exp(-bandwidth * period)
    for k in range(2, 60):
        assert errors[k + 2] - 2 * p * errors[k + 1] + p * p * errors[k] == pytest.approx(0.0, abs=1e-9)
    assert abs(errors[-1]) < 1e-9 * a and o[core.O_EW] == pytest.approx(0.0, abs=1e-12)


def test_second_order_observer_takes_the_noise_of_the_rates_down_thirtyfold():
    """White noise on the measured yaw rate alone (no disturbance): the one-period residual
    (gain 1) differences it over T, std sqrt(2) sigma / T; the second-order observer at
    200 rad/s about 1/32 of that (the square root of the sum of its squared impulse response
    from the rate to the estimate)."""
    from wmr_controllers import core
    robot, period = RobotParams(), 1e-3
    sigma_w = 1e-3  # rad/s on omega: each wheel rate's noise n gives c (n_r - n_l)
    noise = np.random.default_rng(5).normal(0.0, sigma_w / (robot.r / (2 * robot.b)) / math.sqrt(2),
                                            (20000, 2))
    estimates = {}
    for bandwidth in (0.0, 200.0):
        cp = observer_row(robot, bandwidth, period)
        o = np.zeros(core.O_SIZE)
        out = []
        for k, (nr, nl) in enumerate(noise):
            core.observe(cp, o, k * period, nr, nl, 0.0, 0.0)
            out.append(o[core.O_EW])
        estimates[bandwidth] = np.std(out[500:])
    assert estimates[0.0] == pytest.approx(math.sqrt(2) * sigma_w / period, rel=0.03)
    assert 25.0 < estimates[0.0] / estimates[200.0] < 40.0
