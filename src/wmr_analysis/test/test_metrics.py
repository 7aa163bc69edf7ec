"""The figures of a run (wmr_analysis.metrics) on motions whose answers are known in closed form:
the goal reached, the robot at rest at the goal, the overshoot past it."""
import math

import numpy as np
import pytest

from wmr_analysis.metrics import METRIC_KEYS, RunData, compute_metrics, incompletion_reason
from wmr_common.shared import ScenarioParams

T = 0.001   # s
D = 0.01    # m, P_c ahead of P_o
V0, A = 1.0, 2.0  # m/s, m/s^2: the speed on arrival and the braking
SCENARIO = ScenarioParams(goal_tolerance=0.02, rest_speed=0.01, rest_rate=0.05, settle_time=20.0,
                          corner_window=1.5)


def braking_run(stop_past_goal: float, up: bool, keep_braking: bool = False, sideways=0.0,
                seconds=1.0) -> RunData:
    """P_c arrives at the goal of an L-shaped path at V0 along its last leg and brakes at A so that
    it stops ``stop_past_goal`` beyond the goal (then stays, or with ``keep_braking`` is driven
    back at the same acceleration); ``sideways``: P_c that far off the leg, to its right. The
    last leg runs along +y (``up``) or along +x (a straight path). The reference has finished
    at t = 0 (duration 0)."""
    t = np.arange(0, round(seconds / T) + 1) * T
    s0 = stop_past_goal - V0 ** 2 / (2 * A)            # P_c's position along the leg at t = 0
    t_stop = V0 / A
    tt = t if keep_braking else np.minimum(t, t_stop)
    s = s0 + V0 * tt - 0.5 * A * tt ** 2                # along the leg, from the goal
    v = V0 - A * tt
    if up:
        goal, path = (1.0, 1.0), np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
        yaw = np.full_like(t, math.pi / 2)
        x, y = np.full_like(t, 1.0 + sideways), 1.0 + s - D          # P_o = P_c - D (0, 1)
    else:
        goal, path = (2.0, 0.0), np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
        yaw = np.zeros_like(t)
        x, y = 2.0 + s - D, np.full_like(t, -sideways)
    n = len(t)
    return RunData(
        trajectory='hand', scheme='1', period=T, d=D, t=t, x=x, y=y, yaw=yaw, v=v,
        omega=np.zeros(n), ref=np.tile(goal, (n, 1)), progress=np.zeros(n), mode=['track'] * n,
        lyapunov={'track': np.zeros(n)}, tau=np.zeros((n, 2)), transitions=[], path=path,
        corners=[(1.0, 0.0)] if up else [], goal=goal, length=2.0, duration=0.0)


@pytest.mark.parametrize('up', [True, False])
def test_a_robot_braking_through_the_goal_reaches_it_then_comes_to_rest_in_the_tolerance(up):
    """Stop 1 cm past the goal. Reached when P_c is 2 cm short of it:
    s0 + V0 t - A t^2 / 2 = -0.02; at rest from the first sample after V0 - A t = rest_speed;
    the overshoot is how far past the goal P_c is at that sample, 0.01 - v^2 / (2 A)."""
    m = compute_metrics(braking_run(0.01, up), SCENARIO)
    s0 = 0.01 - V0 ** 2 / (2 * A)
    t_reach = (V0 - math.sqrt(V0 ** 2 - 2 * A * (-0.02 - s0))) / A
    t_rest = (V0 - SCENARIO.rest_speed) / A
    assert m['completed']
    assert t_reach <= m['goal_reached_time_s'] < t_reach + T
    assert t_rest < m['completion_time_s'] <= t_rest + T
    v_done = V0 - A * m['completion_time_s']
    assert m['goal_overshoot_m'] == pytest.approx(0.01 - v_done ** 2 / (2 * A), abs=1e-12)
    assert m['average_speed_mps'] == pytest.approx(2.0 / m['completion_time_s'], rel=1e-12)
    assert m['goal_reached_average_speed_mps'] == pytest.approx(2.0 / m['goal_reached_time_s'],
                                                                rel=1e-12)
    assert set(METRIC_KEYS) <= set(m)


def test_the_overshoot_is_measured_along_the_last_leg_not_sideways():
    """1.5 cm to the side of the last leg (within the 2 cm tolerance: the distance to the goal
    at the stop is hypot(0.015, 0.005) = 1.6 cm), stopping 5 mm past the goal: the overshoot is
    the 5 mm along the leg (less the last 25 um braking from rest_speed), not the distance."""
    m = compute_metrics(braking_run(0.005, True, sideways=0.015), SCENARIO)
    assert m['completed']
    v_done = V0 - A * m['completion_time_s']
    assert m['goal_overshoot_m'] == pytest.approx(0.005 - v_done ** 2 / (2 * A), abs=1e-12)


def test_a_robot_that_stops_short_of_the_goal_has_no_overshoot():
    m = compute_metrics(braking_run(-0.01, True), SCENARIO)
    assert m['completed'] and m['goal_overshoot_m'] == 0.0


def test_a_robot_that_drives_through_and_stops_beyond_the_tolerance_has_not_completed():
    """It stops 5 cm past the goal and is driven back through it at speed: the goal was reached
    but the robot was never at rest within 2 cm; the overshoot covers the whole run, 5 cm."""
    run = braking_run(0.05, True, keep_braking=True)
    m = compute_metrics(run, SCENARIO)
    assert not m['completed'] and m['completion_time_s'] is None
    assert m['goal_reached_time_s'] is not None and m['average_speed_mps'] is None
    assert m['goal_overshoot_m'] == pytest.approx(0.05, abs=1e-12)  # the stop is a sample (0.5 s)
    assert 'not at rest within 0.02 m' in incompletion_reason(run, SCENARIO)


def test_the_limits_as_measured_are_the_same_figures_of_the_measured_twist():
    """The braking run (omega 0, braking at A from V0) with a measured twist: v read 5 mm/s high,
    omega read alternately +-delta. True: max |v| = V0, max |v omega| = 0, max |omega'| = 0; as
    measured: V0 + 0.005, (V0 + 0.005) delta, 2 delta / T; without a measured twist, none."""
    run = braking_run(0.01, True)
    assert not any(k.startswith('measured_') for k in compute_metrics(run, SCENARIO))
    delta = 0.004
    n = len(run.t)
    run.v_measured = run.v + 0.005
    run.omega_measured = delta * (1.0 - 2.0 * (np.arange(n) % 2))
    m = compute_metrics(run, SCENARIO)
    assert (m['max_speed_mps'], m['max_lateral_accel_mps2'], m['max_angular_accel_radps2']) == \
        (V0, 0.0, 0.0)
    assert m['measured_max_speed_mps'] == pytest.approx(V0 + 0.005, rel=1e-12)
    assert m['measured_max_lateral_accel_mps2'] == pytest.approx((V0 + 0.005) * delta, rel=1e-12)
    assert m['measured_max_angular_accel_radps2'] == pytest.approx(2 * delta / T, rel=1e-9)
