"""The motion limits (wmr_controllers.limits) and what they give in closed loop.

For a request (v', w') in state (v, w) over a period T with the torque held, write
v_next = v + v' T, w_next = w + w' T. The limiter must return a pair with
    |w'| <= a_max,   |v_next w_next| <= a_lat,   |v_next| <= v_max,
and must return the request itself when the request already satisfies
    |w'| <= a_max,   |v w_next| <= a_lat,   |v_next w_next| <= a_lat,   |v_next| <= v_max.

In closed loop the limits are judged on what the plant does, measured from /odom at the control
rate: speed |v_k|, lateral acceleration |v_k w_k| and angular acceleration |w_k+1 - w_k| / T.
"""
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from wmr_common.conventions import Measurement, Reference, wrap_angle
from wmr_common.shared import Limits, RobotParams
from wmr_controllers.controllers import HeadingController, PositionController
from wmr_controllers.limits import limit_accelerations
from wmr_dynamics_sim.model import NO_FRICTION, Friction, Integrator, Model, odom_fields

PAPER_LIMITS = Limits(max_speed=1.0, max_lateral_accel=3.0, max_angular_accel=3.0)
PAPER = RobotParams()
PLANT_FRICTION = Friction(True, 0.01, 0.0005, 0.5)     # config/plant.yaml
TOL = 1e-9

finite = lambda lo, hi: st.floats(lo, hi, allow_nan=False, allow_infinity=False)
limits = st.builds(Limits, max_speed=finite(0.05, 5.0), max_lateral_accel=finite(0.05, 10.0),
                   max_angular_accel=finite(0.05, 10.0))
periods = finite(1e-4, 0.1)
requests = finite(-1e4, 1e4)


@st.composite
def states_within(draw, lim):
    """(v, w) with |v| <= v_max and |v w| <= a_lat."""
    v = draw(finite(-1.0, 1.0)) * lim.max_speed
    if abs(v) < 1e-9:
        return v, draw(finite(-50.0, 50.0))
    return v, draw(finite(-1.0, 1.0)) * lim.max_lateral_accel / abs(v)


def check_admissible(lim, v, w, v_dot, w_dot, period):
    v_next, w_next = v + v_dot * period, w + w_dot * period
    assert abs(w_dot) <= lim.max_angular_accel
    assert abs(v_next) <= lim.max_speed * (1 + TOL) + TOL
    assert abs(v_next * w_next) <= lim.max_lateral_accel * (1 + TOL) + TOL


@settings(max_examples=1000)
@given(data=st.data(), lim=limits, period=periods, v_dot=requests, w_dot=requests)
def test_every_returned_pair_respects_the_limits(data, lim, period, v_dot, w_dot):
    v, w = data.draw(states_within(lim))
    check_admissible(lim, v, w, *limit_accelerations(lim, v, w, v_dot, w_dot, period), period)


@settings(max_examples=500)
@given(lim=limits, period=periods, v=finite(-20, 20), w=finite(-100, 100), v_dot=requests,
       w_dot=requests)
def test_limits_hold_from_states_beyond_them(lim, period, v, w, v_dot, w_dot):
    """After a disturbance the state may be outside the limits: the next one is inside again."""
    check_admissible(lim, v, w, *limit_accelerations(lim, v, w, v_dot, w_dot, period), period)


@settings(max_examples=1000)
@given(data=st.data(), lim=limits, period=periods, a=finite(-1, 1), b=finite(-1, 1))
def test_an_unsaturated_request_passes_unchanged(data, lim, period, a, b):
    v, w = data.draw(states_within(lim))
    margin = 0.999
    w_dot = margin * a * lim.max_angular_accel
    w_next = w + w_dot * period
    assume(abs(v * w_next) <= margin * lim.max_lateral_accel)
    v_cap = lim.max_speed if w_next == 0 else min(lim.max_speed, lim.max_lateral_accel / abs(w_next))
    v_dot = (margin * b * v_cap - v) / period
    assert limit_accelerations(lim, v, w, v_dot, w_dot, period) == (v_dot, w_dot)


def test_examples_of_each_limit():
    lim, t = PAPER_LIMITS, 0.005
    # angular acceleration
    assert limit_accelerations(lim, 0.0, 0.0, 0.0, 10.0, t) == (0.0, 3.0)
    # speed: 1 m/s at most, reached in one period at most
    v_dot, _ = limit_accelerations(lim, 0.99, 0.0, 100.0, 0.0, t)
    assert 0.99 + v_dot * t == pytest.approx(1.0, abs=1e-12)
    # lateral: at 1 m/s, w_next <= 3 rad/s
    _, w_dot = limit_accelerations(lim, 1.0, 2.995, 0.0, 3.0, t)
    assert 2.995 + w_dot * t == pytest.approx(3.0, abs=1e-12)
    # lateral through the speed: at w = 6 rad/s, v_next <= 0.5 m/s
    v_dot, _ = limit_accelerations(lim, 0.4, 6.0, 100.0, 0.0, t)
    assert 0.4 + v_dot * t == pytest.approx(0.5, abs=1e-12)


# --- closed loop around a sharp corner ----------------------------------------------------------------

def corner_reference(t_corner, speed=1.0, hold=False):
    """P_c reference along +x at ``speed``; at t_corner it turns to +y (a 90-degree corner at
    (t_corner speed, 0)). With ``hold`` it stays at the corner with the new heading and zero
    velocity (Scheme 1's turn on the spot)."""
    d = PAPER.d

    def at(t):
        if t < t_corner:
            return Reference(d + speed * t, 0.0, 0.0, speed, 0.0, 0.0, 0.0, 0.0, 0.0, stamp=t,
                             progress=t)
        if hold:
            return Reference(d + speed * t_corner, 0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                             stamp=t, progress=t_corner)
        return Reference(d + speed * t_corner, speed * (t - t_corner), math.pi / 2, 0.0, speed,
                         0.0, 0.0, 0.0, 0.0, stamp=t, progress=t)
    return at


def closed_loop_maxima(ctrl, ref_at, friction, duration, s0=None, period=0.001, substeps=2):
    """Run ``ctrl`` on the plant as the nodes do (its disturbance observer fed with each step's
    wheel rates and the torques applied over the last period); return the measured maxima
    (speed, lateral, angular) over the run, from /odom at the control rate, and the final state."""
    integ = Integrator(Model(PAPER, friction), period, substeps)
    s = np.zeros(7) if s0 is None else np.array(s0, dtype=float)
    speeds, omegas = [], []
    applied = (0.0, 0.0)
    for k in range(round(duration / period)):
        m = Measurement.as_received(k * period, odom_fields(PAPER, s))
        speeds.append(m.v)
        omegas.append(m.omega)
        ctrl.observe(k * period, s[5], s[6], applied)
        applied = ctrl.torques(m, ref_at(k * period))
        s = integ.step(s, *applied)
    speeds, omegas = np.array(speeds), np.array(omegas)
    return (np.abs(speeds).max(), np.abs(speeds * omegas).max(),
            (np.abs(np.diff(omegas)) / period).max()), s


def assert_within(maxima, lim, rel=0.02):
    speed, lateral, angular = maxima
    assert speed <= lim.max_speed * (1 + rel), maxima
    assert lateral <= lim.max_lateral_accel * (1 + rel), maxima
    assert angular <= lim.max_angular_accel * (1 + rel), maxima


def test_controller_1_around_a_sharp_corner_without_friction_keeps_the_limits():
    ctrl = PositionController(PAPER, PAPER_LIMITS, (16, 16), (8, 8), 0.001)  # stiff: the limiter is exercised
    maxima, _ = closed_loop_maxima(ctrl, corner_reference(2.0), NO_FRICTION, 6.0)
    assert_within(maxima, PAPER_LIMITS)
    assert maxima[0] > 0.99 and maxima[1] > 2.9 and maxima[2] > 2.9   # the limits were active


def test_controller_1_around_a_sharp_corner_with_friction_keeps_the_limits():
    """Scheme 2 at a corner with the plant's friction (config/plant.yaml). The limiter bounds
    the acceleration of the friction-free model the controller inverts; the friction's yaw
    acceleration (up to 2 b F_c / (r I_o) = 6.3 rad/s^2 from the Coulomb term alone) is what the
    controller's disturbance observer estimates and compensates."""
    ctrl = PositionController(PAPER, PAPER_LIMITS, (4, 4), (4, 4), 0.001)
    maxima, _ = closed_loop_maxima(ctrl, corner_reference(2.0), PLANT_FRICTION, 6.0)
    assert_within(maxima, PAPER_LIMITS)


def test_controller_2_turns_on_the_spot_without_friction_within_the_limits():
    ctrl = HeadingController(PAPER, PAPER_LIMITS, (100, 25), (20, 10), 0.001)
    s0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    maxima, s = closed_loop_maxima(ctrl, corner_reference(0.0, hold=True), NO_FRICTION, 3.0, s0)
    assert_within(maxima, PAPER_LIMITS)
    assert abs(wrap_angle(s[2] - math.pi / 2)) < 0.01
    # a 90-degree turn under 3 rad/s^2 takes at least 2 sqrt(pi/2 / 3) = 1.45 s
    assert maxima[2] > 2.9


def test_controller_2_turns_on_the_spot_with_friction_within_the_limits():
    """Scheme 1's turn at a corner with the plant's friction: the turn must complete (within
    3 s; 1.45 s is the least the angular-acceleration limit allows) and keep the limits. With the
    wheels turning in opposite directions the Coulomb torques oppose the turn with 6.3 rad/s^2,
    more than the 3 rad/s^2 the limiter lets the controller command: without the disturbance
    compensation the robot stalls (test_the_uncompensated_turn_stalls)."""
    ctrl = HeadingController(PAPER, PAPER_LIMITS, (100, 25), (20, 10), 0.001)
    s0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    maxima, s = closed_loop_maxima(ctrl, corner_reference(0.0, hold=True), PLANT_FRICTION, 3.0, s0)
    assert_within(maxima, PAPER_LIMITS)
    assert abs(wrap_angle(s[2] - math.pi / 2)) < 0.01, s[2]


def test_friction_yaw_acceleration_exceeds_the_angular_limit():
    """The figure the two tests above rest on, from the model: turning on the spot at a wheel
    rate far above the tanh smoothing, zero torque, the yaw deceleration is 2 b F_c / (r I_o)."""
    model = Model(PAPER, PLANT_FRICTION)
    omega_wheel = 50.0                                      # 100 x the smoothing rate
    acc = model.wheel_accelerations(omega_wheel, -omega_wheel, 0.0, 0.0)
    w_dot = PAPER.c * (acc[0] - acc[1])
    i_o = PAPER.inertia + PAPER.mass * PAPER.d ** 2
    expected = -(2 * PAPER.b * 0.01 / PAPER.r
                 + 2 * PAPER.b * 0.0005 * omega_wheel * PAPER.r / PAPER.r ** 2) / i_o
    assert w_dot == pytest.approx(expected, rel=1e-6)
    assert abs(w_dot) > 2 * PAPER_LIMITS.max_angular_accel


def test_the_uncompensated_turn_stalls():
    """The controller as printed (no disturbance compensation) cannot turn on the spot against the
    configured Coulomb friction within the angular-acceleration limit."""
    ctrl = HeadingController(PAPER, PAPER_LIMITS, (100, 25), (20, 10), 0.001, compensation=False)
    _, s = closed_loop_maxima(ctrl, corner_reference(0.0, hold=True), PLANT_FRICTION, 3.0,
                              np.zeros(7))
    assert abs(wrap_angle(s[2] - math.pi / 2)) > 1.0, s[2]
