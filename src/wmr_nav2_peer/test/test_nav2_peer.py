"""The Nav2 peer's pure core against hand-derived expectations: the Rotation Shim's hysteresis and
rotation-speed bound, pure pursuit's lookahead and curvature on hand-made geometry, the regulated
speed, and the inner loop's response on the dynamic model against its closed form."""
import math

import numpy as np
import pytest

from wmr_common.conventions import Measurement
from wmr_common.shared import Limits, RobotParams
from wmr_controllers.registry import controller_class, kinds
from wmr_nav2_peer.nav2_peer import (Nav2PeerController, RotationShim, Route, RppParams,
                                     ShimParams, approach_constraint, curvature,
                                     curvature_constraint, lookahead_distance, lookahead_point,
                                     regulated_speed, rotate_to_heading, sampled_point)
from wmr_dynamics_sim.model import Integrator, Model, initial_state, odom_fields

SHIM = ShimParams(max_angular_accel=3.0)  # Nav2's thresholds, the paper's angular limit
RPP = RppParams(desired_linear_vel=1.0, use_velocity_scaled_lookahead_dist=True)


def straight(length=5.0, y=0.0, spacing=0.05):
    n = int(round(length / spacing)) + 1
    return np.column_stack([np.linspace(0.0, length, n), np.full(n, y)])


# --- Rotation Shim ---------------------------------------------------------------------------------
def test_shim_engages_above_the_threshold_and_hands_back_below_the_disengage_threshold():
    shim = RotationShim(SHIM)
    shim.new_plan()
    assert not shim.engaged(0.78)            # below 0.785: straight to RPP, the plan handed on
    assert not shim.engaged(1.5)             # the same plan is not checked again
    shim.new_plan()
    assert shim.engaged(-0.79)               # |e| > 0.785 (either side)
    assert shim.engaged(0.5)                 # rotating: 0.5 is above the disengage 0.3925
    assert shim.engaged(0.3926)
    assert not shim.engaged(0.392)           # below 0.3925: hand back
    assert not shim.in_rotation and not shim.path_updated
    shim.new_plan()
    assert not shim.engaged(0.5)             # not rotating: 0.5 is below the engage threshold


def test_rotation_speed_is_bounded_by_the_stopping_speed_the_window_and_the_rotation_speed():
    dt = 0.05
    # far from the heading, at rest: one period of the angular acceleration, 3 * 0.05
    assert rotate_to_heading(1.0, 0.0, SHIM, dt) == pytest.approx(0.15)
    assert rotate_to_heading(-1.0, 0.0, SHIM, dt) == pytest.approx(-0.15)
    # turning fast already: the rotation speed 1.8 rad/s
    assert rotate_to_heading(2.0, 1.8, SHIM, dt) == pytest.approx(1.8)
    # close to the heading: sqrt(2 alpha |e|), the speed from which alpha stops it at the heading
    assert rotate_to_heading(0.01, 1.8, SHIM, dt) == pytest.approx(math.sqrt(2 * 3.0 * 0.01))
    assert rotate_to_heading(-0.2, -1.8, SHIM, dt) == pytest.approx(-math.sqrt(2 * 3.0 * 0.2))


def test_sampled_point_is_the_first_pose_at_the_sampling_distance_from_the_plan_start():
    plan = straight(2.0)
    assert sampled_point(plan, 0.5) == pytest.approx([0.5, 0.0])
    corner = np.array([[0.0, 0.0], [0.3, 0.0], [0.3, 0.3], [0.3, 0.6]])
    # hypot(0.3, 0.3) = 0.42 < 0.5; hypot(0.3, 0.6) = 0.67: the last
    assert sampled_point(corner, 0.5) == pytest.approx([0.3, 0.6])
    assert sampled_point(corner, 5.0) == pytest.approx([0.3, 0.6])  # none far enough: the last


# --- Regulated Pure Pursuit ------------------------------------------------------------------------
@pytest.mark.parametrize('radius, theta', [(0.5, 0.4), (2.0, 0.2), (1.0, -0.7)])
def test_curvature_of_a_lookahead_point_on_a_circle_through_the_robot_is_one_over_its_radius(radius, theta):
    # the circle tangent to the robot's heading at the robot, centre (0, R); theta < 0: the other way
    point = (radius * math.sin(abs(theta)), math.copysign(radius * (1 - math.cos(theta)), theta))
    assert curvature(point) == pytest.approx(math.copysign(1.0 / radius, theta))


def test_curvature_is_two_y_over_l_squared_and_zero_at_the_robot():
    assert curvature((0.6, 0.3)) == pytest.approx(2 * 0.3 / (0.36 + 0.09))
    assert curvature((0.02, 0.01)) == 0.0   # within 0.001 m^2


def test_lookahead_distance_scales_with_speed_between_its_bounds():
    assert lookahead_distance(0.4, RPP) == pytest.approx(0.6)    # 0.4 * 1.5
    assert lookahead_distance(-0.4, RPP) == pytest.approx(0.6)
    assert lookahead_distance(0.1, RPP) == pytest.approx(0.3)    # min
    assert lookahead_distance(1.0, RPP) == pytest.approx(0.9)    # max
    assert lookahead_distance(1.0, RppParams()) == pytest.approx(0.6)  # not scaled: lookahead_dist


def test_lookahead_point_on_a_parallel_line_is_where_the_circle_crosses_it():
    line = straight(3.0, y=0.3)
    point = lookahead_point(line, 0.9)
    assert point == pytest.approx([math.sqrt(0.81 - 0.09), 0.3])
    assert curvature(point) == pytest.approx(2 * 0.3 / 0.81)
    assert lookahead_point(straight(0.5), 0.9) == pytest.approx([0.5, 0.0])  # the last pose


def test_regulated_speed_scales_with_radius_below_the_minimum_radius():
    far = straight(5.0)
    assert regulated_speed(0.0, far, RPP) == pytest.approx(1.0)
    assert regulated_speed(1 / 2.0, far, RPP) == pytest.approx(1.0)          # r = 2 > 0.9
    assert regulated_speed(1 / 0.45, far, RPP) == pytest.approx(0.45 / 0.9)  # r / r_min
    assert regulated_speed(-1 / 0.45, far, RPP) == pytest.approx(0.5)
    assert regulated_speed(1 / 0.1, far, RPP) == pytest.approx(0.25)          # min speed
    assert curvature_constraint(0.8, 1 / 0.3, 0.9) == pytest.approx(0.8 / 3)


def test_approach_scaling_near_the_goal():
    near = straight(0.3)   # 0.3 m of plan left < 0.6: scaled by 0.3 / 0.6
    assert regulated_speed(0.0, near, RPP) == pytest.approx(0.5)
    assert approach_constraint(1.0, straight(0.01, spacing=0.01), 0.05, 0.6) == pytest.approx(0.05)
    assert approach_constraint(0.2, straight(1.0), 0.05, 0.6) == pytest.approx(0.2)  # far: unscaled


def test_route_prunes_behind_the_robot_and_measures_the_distance_to_it():
    route = Route(np.vstack([straight(2.0), [[2.0, 0.5], [2.0, 1.0]]]))
    local = route.local_plan(1.0, 0.2, math.pi / 2, search=1.5, extent=1.5)
    assert route.begin == 20                        # the pose (1.0, 0.0)
    assert local[0] == pytest.approx([-0.2, 0.0])   # robot frame: heading +y
    distance, heading = route.distance_and_heading(1.02, 0.2, 1.5)
    assert distance == pytest.approx(0.2) and heading == pytest.approx(0.0)
    route.local_plan(0.0, 0.0, 0.0, search=1.5, extent=1.5)
    assert route.begin == 20                        # pruned: never back


# --- the inner loop on the dynamic model -----------------------------------------------------------
def _peer(**kwargs):
    return Nav2PeerController(RobotParams(), Limits(), 0.001, SHIM, RPP, compensation=False, **kwargs)


def _run(peer, command, steps):
    """The peer's inner loop towards a fixed command on the frictionless model; (v, omega) per step."""
    robot = RobotParams()
    integrator = Integrator(Model(robot), 0.001, 2)
    state = initial_state()
    out = []
    for k in range(steps):
        m = Measurement.as_received(k * 1e-3, odom_fields(robot, state))
        out.append((m.v, m.omega))
        state = integrator.step(state, *peer.inner_loop(m, *command))
    return np.array(out)


def test_a_step_in_the_speed_command_gives_the_first_order_response():
    t_v = 0.05
    out = _run(_peer(time_constant=(t_v, 0.05)), (0.5, 0.0), 300)
    k = np.arange(300)
    # per period v_k+1 = v_k + (T / T_v) (v_c - v_k): v_k = v_c (1 - (1 - T / T_v)^k)
    np.testing.assert_allclose(out[:, 0], 0.5 * (1 - (1 - 0.001 / t_v) ** k), atol=1e-9)
    assert np.max(np.abs(out[:, 1])) < 1e-12
    # and the continuous first order it samples, to O(T / T_v)
    np.testing.assert_allclose(out[:, 0], 0.5 * (1 - np.exp(-k * 0.001 / t_v)), atol=0.5 * 0.02 * 0.4)


def test_a_step_in_the_rotation_command_gives_the_first_order_response():
    t_w = 0.1
    out = _run(_peer(time_constant=(0.05, t_w)), (0.0, 0.2), 500)   # 2 rad/s^2 < 3 at first
    k = np.arange(500)
    # the Coriolis term changes within a period, so the discrete form holds to O(T^2)
    np.testing.assert_allclose(out[:, 1], 0.2 * (1 - (1 - 0.001 / t_w) ** k), atol=1e-5)
    assert np.max(np.abs(out[:, 0])) < 1e-5                          # no forward drift


def test_the_angular_acceleration_limit_binds_a_large_rotation_step():
    out = _run(_peer(time_constant=(0.05, 0.05)), (0.0, 1.0), 100)   # asks 20 rad/s^2
    rate = np.diff(out[:, 1]) / 0.001
    assert np.max(np.abs(rate)) <= 3.0 * 1.001
    assert rate[:10] == pytest.approx(3.0, rel=1e-3)


# --- the kind ----------------------------------------------------------------------------------------
def test_the_kind_is_registered_and_follows_the_path_without_the_reference():
    assert 'nav2_peer' in kinds() and controller_class('nav2_peer') is Nav2PeerController
    peer = _peer()
    with pytest.raises(RuntimeError):
        peer.torques(Measurement(0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    peer.set_path(straight(5.0))
    m = Measurement(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert peer.twist(m) == pytest.approx((1.0, 0.0))    # on a straight path: full speed ahead
    # V at rest on the path, aligned: the inner-loop term (T_v * 1 m/s)^2 / 2 alone
    assert peer.lyapunov(m) == pytest.approx(0.5 * (0.05 * 1.0) ** 2)
    # the twist is held for the controller period (20 Hz): a step later, another pose, same twist
    assert peer.twist(Measurement(0.001, 0.0, 0.3, 0.5, 0.0, 0.0)) == pytest.approx((1.0, 0.0))
    assert peer.twist(Measurement(0.05, 0.0, 0.3, 0.0, 0.0, 0.0)) != pytest.approx((1.0, 0.0))


def test_rpp_rotates_in_place_to_a_carrot_beyond_its_minimum_angle_and_to_the_goal_heading():
    from wmr_nav2_peer.nav2_peer import rpp_rotation
    off = (0.9 * math.cos(0.8), 0.9 * math.sin(0.8))               # 0.8 rad > 0.785
    assert rpp_rotation(off, 0.0, 0.0, False, RPP) == pytest.approx(0.8)
    assert rpp_rotation((0.9 * math.cos(0.78), -0.9 * math.sin(0.78)), 0.0, 0.0, False, RPP) is None
    assert rpp_rotation((0.005, 0.0), 0.3, 0.0, True, RPP) == pytest.approx(-0.3)  # at the goal
    assert rpp_rotation(off, 0.0, 0.0, False, RppParams(use_rotate_to_heading=False)) is None


def test_crossed_lookahead_bounds_or_hysteresis_are_refused_naming_the_parameter():
    from wmr_common.params import ConfigError
    from wmr_controllers.registry import controller_values, make_controller
    base = {'kind': 'nav2_peer'}
    assert isinstance(make_controller(controller_values(base)), Nav2PeerController)
    for key, value in (('rpp.min_lookahead_dist', 1.0), ('shim.angular_disengage_threshold', 0.8)):
        with pytest.raises(ConfigError, match=key.replace('.', r'\.')):
            make_controller(controller_values({**base, key: value}))
