"""Reference trajectories against the paper's description (Fig. 5, Sec. 4.2), closed-form
geometry and finite differences of the sampled positions."""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr_common.params import ConfigError, load_parameter_files, validate
from wmr_trajectory.trajectories import (TRAJECTORY_SCHEMA, Circle, Corner, FigureEight, Polyline,
                                         Sample, Trajectory, make_trajectory, reference_at,
                                         staircase)

CONFIG = Path(__file__).resolve().parents[3] / 'config' / 'trajectory.yaml'


def position(s: Sample) -> np.ndarray:
    return np.array([s.x, s.y])


def velocity(s: Sample) -> np.ndarray:
    return np.array([s.vx, s.vy])


def acceleration(s: Sample) -> np.ndarray:
    return np.array([s.ax, s.ay])


def wrap(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


# --- the paper's staircases (Fig. 5) ------------------------------------------------------------

@pytest.mark.parametrize('leg, goal, length', [(20.0, (80.0, 80.0), 160.0), (3.0, (12.0, 12.0), 24.0)])
def test_staircase_goal_length_and_corners_follow_fig5(leg, goal, length):
    traj = staircase(leg, 8, 1.0)
    assert traj.start == (0.0, 0.0, 0.0)
    assert traj.goal == pytest.approx(goal, abs=1e-12)
    assert traj.length == pytest.approx(length, rel=1e-12)
    assert traj.duration == pytest.approx(length / 1.0, rel=1e-12)  # 1 m/s (Sec. 4.2)
    corners = traj.corners()
    assert len(corners) == 7  # 8 legs: a corner between each pair of consecutive legs
    # Leg k (0-based) runs +x for even k, +y for odd k; corner k joins legs k and k + 1.
    x = y = 0.0
    for k, corner in enumerate(corners):
        if k % 2 == 0:
            x += leg
        else:
            y += leg
        assert corner.index == k
        assert (corner.x, corner.y) == pytest.approx((x, y), abs=1e-12)
        assert corner.progress == pytest.approx((k + 1) * leg, rel=1e-12)
        before, after = (0.0, math.pi / 2) if k % 2 == 0 else (math.pi / 2, 0.0)
        assert corner.heading_before == pytest.approx(before, abs=1e-12)
        assert corner.heading_after == pytest.approx(after, abs=1e-12)


def test_staircase_velocity_alternates_between_x_and_y_at_the_given_speed():
    traj = staircase(3.0, 8, 0.5)
    for k in range(8):
        mid = (k + 0.5) * 3.0 / 0.5
        s = traj.sample(mid)
        expected = (0.5, 0.0) if k % 2 == 0 else (0.0, 0.5)
        assert (s.vx, s.vy) == pytest.approx(expected, abs=1e-15)
        assert (s.ax, s.ay, s.yaw_rate, s.yaw_accel) == (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize('bad', [dict(leg_length=0.0, legs=8), dict(leg_length=-1.0, legs=8),
                                 dict(leg_length=3.0, legs=0), dict(leg_length=3.0, legs=2.5)])
def test_staircase_refuses_meaningless_input(bad):
    with pytest.raises(ValueError):
        staircase(speed=1.0, **bad)


# --- polylines -----------------------------------------------------------------------------------

coordinate = st.floats(-50.0, 50.0, allow_nan=False)
polyline_points = st.lists(st.tuples(coordinate, coordinate), min_size=2, max_size=8).filter(
    lambda pts: all(math.dist(a, b) > 1e-3 for a, b in zip(pts, pts[1:])))
speeds = st.floats(0.1, 5.0)


def corner_vertices(points):
    """Indices of the interior vertices where the direction of travel changes (cross or dot test)."""
    out = []
    for i in range(1, len(points) - 1):
        u = np.subtract(points[i], points[i - 1])
        w = np.subtract(points[i + 1], points[i])
        cross = u[0] * w[1] - u[1] * w[0]
        if abs(cross) > 1e-9 * np.linalg.norm(u) * np.linalg.norm(w) or np.dot(u, w) < 0.0:
            out.append(i)
    return out


@settings(max_examples=60, deadline=None)
@given(polyline_points, speeds)
def test_polyline_length_duration_and_corners(points, speed):
    traj = Polyline(points, speed)
    length = sum(math.dist(a, b) for a, b in zip(points, points[1:]))
    assert traj.length == pytest.approx(length, rel=1e-12)
    assert traj.duration == pytest.approx(length / speed, rel=1e-12)
    assert traj.start[:2] == pytest.approx(points[0], abs=1e-12)
    assert traj.goal == pytest.approx(points[-1], abs=1e-12)
    # A vertex is a corner exactly where the direction of travel changes; it is reached after
    # the path length up to it, run at the speed.
    expected = corner_vertices(points)
    got = traj.corners()
    assert len(got) == len(expected)
    for k, (corner, i) in enumerate(zip(got, expected)):
        assert corner.index == k
        assert (corner.x, corner.y) == pytest.approx(points[i], abs=1e-9)
        along = sum(math.dist(a, b) for a, b in zip(points[:i], points[1:i + 1]))
        assert corner.progress == pytest.approx(along / speed, rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(polyline_points, speeds)
def test_polyline_position_is_continuous_and_velocity_turns_by_the_corner_angle(points, speed):
    traj = Polyline(points, speed)
    eps = 1e-7
    for corner, i in zip(traj.corners(), corner_vertices(points)):
        at = traj.sample(corner.progress)
        # Right-continuous: at the corner with the new heading.
        assert (at.x, at.y) == pytest.approx((corner.x, corner.y), abs=1e-9)
        assert at.yaw == pytest.approx(corner.heading_after, abs=1e-12)
        before = traj.sample(corner.progress - eps)
        after = traj.sample(corner.progress + eps)
        assert before.yaw == pytest.approx(corner.heading_before, abs=1e-12)
        for s in (before, after):  # within speed * eps of the corner on either side
            assert math.dist((s.x, s.y), (corner.x, corner.y)) <= speed * eps * (1 + 1e-6) + 1e-9
        # The velocity turns by the angle between the incoming and outgoing segments.
        u = np.subtract(points[i], points[i - 1])
        w = np.subtract(points[i + 1], points[i])
        angle = math.atan2(u[0] * w[1] - u[1] * w[0], float(np.dot(u, w)))
        v0, v1 = velocity(before), velocity(after)
        turned = math.atan2(v0[0] * v1[1] - v0[1] * v1[0], float(np.dot(v0, v1)))
        assert wrap(turned - angle) == pytest.approx(0.0, abs=1e-9)
        assert wrap(corner.heading_after - corner.heading_before - angle) == pytest.approx(0.0, abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(polyline_points, speeds, st.floats(0.0, 1.0))
def test_polyline_on_a_segment_moves_straight_at_the_speed(points, speed, fraction):
    traj = Polyline(points, speed)
    p = fraction * traj.duration
    s = traj.sample(p)
    if p < traj.duration - 1e-9:
        assert np.linalg.norm(velocity(s)) == pytest.approx(speed, rel=1e-12)
        assert math.atan2(s.vy, s.vx) == pytest.approx(s.yaw, abs=1e-12)
        assert (s.ax, s.ay, s.yaw_rate, s.yaw_accel) == (0.0, 0.0, 0.0, 0.0)
    # The distance travelled along the path is speed * p: compare with the arc length of the
    # point on the polyline, found by walking the segments.
    walked, remaining = np.array(points[0], float), speed * p
    for a, b in zip(points, points[1:]):
        seg = math.dist(a, b)
        if remaining <= seg:
            walked = np.add(a, np.subtract(b, a) * (remaining / seg))
            break
        remaining -= seg
        walked = np.array(b, float)
    assert position(s) == pytest.approx(walked, abs=1e-9)


def test_polyline_refuses_repeated_points_and_bad_shapes():
    with pytest.raises(ValueError, match='distinct'):
        Polyline([(0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (2.0, 1.0)], 1.0)
    with pytest.raises(ValueError):
        Polyline([(0.0, 0.0)], 1.0)
    with pytest.raises(ValueError):
        Polyline([(0.0, 0.0), (1.0, 0.0)], 0.0)
    with pytest.raises(ValueError):
        Polyline([(0.0, 0.0), (math.inf, 0.0)], 1.0)


def test_collinear_vertex_is_no_corner_and_a_reversal_is():
    traj = Polyline([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (0.5, 0.0)], 1.0)
    corners = traj.corners()
    assert [(c.x, c.y) for c in corners] == [(2.0, 0.0)]
    assert abs(wrap(corners[0].heading_after - corners[0].heading_before)) == pytest.approx(math.pi)
    assert corners[0].progress == pytest.approx(2.0)


# --- look-ahead and the end ---------------------------------------------------------------------

def test_next_corner_is_the_first_corner_strictly_ahead():
    traj = staircase(3.0, 8, 1.0)
    corners = traj.corners()
    assert traj.next_corner(-1.0) is corners[0]
    assert traj.next_corner(0.0) is corners[0]
    assert traj.next_corner(2.999) is corners[0]
    assert traj.next_corner(3.0) is corners[1]  # reached: the look-ahead moves on
    assert traj.next_corner(3.5) is corners[1]
    assert traj.next_corner(17.9) is corners[5]
    assert traj.next_corner(18.0) is corners[6]
    assert traj.next_corner(21.0) is None
    assert traj.next_corner(100.0) is None
    assert Circle(1.0, 1.0, 1.0).next_corner(0.0) is None


@pytest.mark.parametrize('traj, heading', [
    (staircase(3.0, 8, 1.0), math.pi / 2),
    (staircase(3.0, 7, 1.0), 0.0),
    (Polyline([(0.0, 0.0), (1.0, 1.0), (0.0, 2.0)], 2.0), 3 * math.pi / 4),
    (Circle(2.0, 1.0, 1.0), 0.0),
    (Circle(2.0, 0.25, 1.0), math.pi / 2),
    (FigureEight(2.0, 1.0, 1.0), 0.0),
])
def test_past_the_end_the_reference_rests_at_the_goal_with_the_final_heading(traj, heading):
    for p in (traj.duration, traj.duration + 0.01, traj.duration + 1e3):
        s = traj.sample(p)
        assert (s.x, s.y) == pytest.approx(traj.goal, abs=1e-12)
        assert wrap(s.yaw - heading) == pytest.approx(0.0, abs=1e-9)
        assert (s.vx, s.vy, s.ax, s.ay, s.yaw_rate, s.yaw_accel) == (0.0,) * 6
    # The goal is where the moving reference arrives.
    near = traj.sample(traj.duration - 1e-6)
    assert math.dist((near.x, near.y), traj.goal) < 1e-5


@pytest.mark.parametrize('traj', [staircase(3.0, 8, 1.0), Circle(2.0, 1.0, 1.0), FigureEight(1.0, 1.0, 1.0)])
def test_progress_before_the_start_is_the_start(traj):
    assert traj.sample(-5.0) == traj.sample(0.0)
    assert (traj.sample(0.0).x, traj.sample(0.0).y, traj.sample(0.0).yaw) == traj.start


# --- smooth curves ------------------------------------------------------------------------------

def finite_difference_check(traj: Trajectory, progress: float, radius: float, h: float):
    """Central differences (step ``h`` s) of position, velocity, yaw and yaw rate against the
    reported derivatives, to 1e-6 of each derivative's natural scale for speed v and size R:
    v, v^2 / R, v / R and v^2 / R^2."""
    v = traj.speed  # type: ignore[attr-defined]  # the constant-speed trajectories tested here
    lo, mid, hi = traj.sample(progress - h), traj.sample(progress), traj.sample(progress + h)
    pairs = [
        ((position(hi) - position(lo)) / (2 * h), velocity(mid), v),
        ((velocity(hi) - velocity(lo)) / (2 * h), acceleration(mid), v ** 2 / radius),
        (np.array([wrap(hi.yaw - lo.yaw) / (2 * h)]), np.array([mid.yaw_rate]), v / radius),
        (np.array([(hi.yaw_rate - lo.yaw_rate) / (2 * h)]), np.array([mid.yaw_accel]), (v / radius) ** 2),
    ]
    for numeric, reported, scale in pairs:
        assert np.linalg.norm(numeric - reported) <= 1e-6 * scale, (progress, numeric, reported)


smooth_params = st.tuples(st.floats(0.3, 10.0), st.floats(0.2, 3.0), st.floats(0.2, 2.0))


@settings(max_examples=40, deadline=None)
@given(smooth_params, st.floats(0.001, 0.999))
def test_circle_derivatives_match_finite_differences(params, fraction):
    radius, laps, speed = params
    traj = Circle(radius, laps, speed)
    h = 1e-5 * radius / speed
    p = h + fraction * (traj.duration - 2 * h)
    finite_difference_check(traj, p, radius, h)


@settings(max_examples=40, deadline=None)
@given(smooth_params, st.floats(0.001, 0.999))
def test_figure_eight_derivatives_match_finite_differences(params, fraction):
    radius, laps, speed = params
    traj = FigureEight(radius, laps, speed)
    h = 1e-5 * radius / speed
    p = h + fraction * (traj.duration - 2 * h)
    finite_difference_check(traj, p, radius, h)


@settings(max_examples=40, deadline=None)
@given(smooth_params, st.floats(0.0, 0.999999))
def test_smooth_curves_run_at_constant_speed_with_yaw_along_the_velocity(params, fraction):
    radius, laps, speed = params
    for traj in (Circle(radius, laps, speed), FigureEight(radius, laps, speed)):
        s = traj.sample(fraction * traj.duration)
        assert np.linalg.norm(velocity(s)) == pytest.approx(speed, rel=1e-9)
        assert wrap(math.atan2(s.vy, s.vx) - s.yaw) == pytest.approx(0.0, abs=1e-9)
        # Constant speed: the acceleration is normal to the velocity, of size speed^2 * curvature,
        # and speed * curvature is the yaw rate.
        a, v = acceleration(s), velocity(s)
        assert abs(np.dot(a, v)) <= 1e-9 * speed ** 3 / radius
        cross = v[0] * a[1] - v[1] * a[0]
        assert cross / speed ** 2 == pytest.approx(s.yaw_rate, rel=1e-9, abs=1e-12 / radius)


@settings(max_examples=40, deadline=None)
@given(smooth_params, st.floats(0.0, 1.0))
def test_circle_has_centre_0_r_and_curvature_one_over_r(params, fraction):
    radius, laps, speed = params
    traj = Circle(radius, laps, speed)
    s = traj.sample(fraction * traj.duration * 0.999999)
    assert math.dist((s.x, s.y), (0.0, radius)) == pytest.approx(radius, rel=1e-12)
    assert s.yaw_rate == pytest.approx(speed / radius, rel=1e-12)  # counter-clockwise
    assert np.linalg.norm(acceleration(s)) == pytest.approx(speed ** 2 / radius, rel=1e-12)
    assert s.yaw_accel == 0.0
    # The acceleration points at the centre.
    to_centre = np.array([0.0, radius]) - position(s)
    magnitude = np.linalg.norm(acceleration(s))
    assert np.dot(acceleration(s), to_centre) == pytest.approx(magnitude * radius, rel=1e-9)
    assert traj.length == pytest.approx(2 * math.pi * radius * laps, rel=1e-12)


@pytest.mark.parametrize('laps', [1.0, 2.0, 3.0])
def test_circle_and_figure_eight_close_after_whole_laps(laps):
    for traj in (Circle(1.5, laps, 1.0), FigureEight(1.5, laps, 1.0)):
        assert traj.start == (0.0, 0.0, 0.0)
        assert traj.goal == pytest.approx((0.0, 0.0), abs=1e-9)
        # Just before the end the reference heads +x into the origin at the speed.
        s = traj.sample(traj.duration - 1e-9)
        assert (s.vx, s.vy) == pytest.approx((1.0, 0.0), abs=1e-6)
        assert traj.corners() == []


def test_circle_quarter_lap_closed_form():
    traj = Circle(2.0, 1.0, 0.5)
    s = traj.sample(0.25 * 2 * math.pi * 2.0 / 0.5)
    assert (s.x, s.y, s.yaw) == pytest.approx((2.0, 2.0, math.pi / 2), abs=1e-12)
    assert (s.vx, s.vy) == pytest.approx((0.0, 0.5), abs=1e-12)
    assert (s.ax, s.ay) == pytest.approx((-0.125, 0.0), abs=1e-12)


def figure_eight_residual(x, y, radius):
    """Implicit equation of the curve x = R sin 2u, y = 2 R sin^3 u: with s = cbrt(y / 2R) = sin u,
    x^2 = 4 R^2 s^2 (1 - s^2)."""
    s = np.cbrt(np.asarray(y) / (2 * radius))
    return np.asarray(x) ** 2 - 4 * radius ** 2 * s ** 2 * (1 - s ** 2)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.3, 10.0), st.floats(0.0, 1.0))
def test_figure_eight_lies_on_its_curve_inside_two_lobes(radius, fraction):
    traj = FigureEight(radius, 1.0, 1.0)
    s = traj.sample(fraction * traj.duration)
    assert abs(figure_eight_residual(s.x, s.y, radius)) <= 1e-9 * radius ** 2
    assert -radius * (1 + 1e-12) <= s.x <= radius * (1 + 1e-12)
    assert abs(s.y) <= 2 * radius * (1 + 1e-12)


def test_figure_eight_length_shape_and_crossing():
    radius = 2.0
    traj = FigureEight(radius, 1.0, 1.0)
    # Length of one lap: a polyline through 2 million points of the parametrisation.
    u = np.linspace(0.0, 2 * math.pi, 2_000_001)
    pts = np.column_stack((radius * np.sin(2 * u), 2 * radius * np.sin(u) ** 3))
    assert traj.length == pytest.approx(np.hypot(*np.diff(pts, axis=0).T).sum(), rel=1e-9)
    # The curve is symmetric under (x, y) -> (x, -y) traversed in the same direction of x, so
    # half way it crosses the origin heading +x, at an inflection point (curvature 0).
    half = traj.sample(traj.duration / 2)
    assert (half.x, half.y) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert (half.vx, half.vy) == pytest.approx((1.0, 0.0), abs=1e-9)
    assert half.yaw_rate == pytest.approx(0.0, abs=1e-9)
    # A quarter of the way: the top of the upper lobe, heading -x; the far end of a lobe of a
    # curve y = 2R sin^3 u, x = R sin 2u has curvature |y''| / x'^2 = 6R / 4R^2 = 1.5 / R, left turn.
    top = traj.sample(traj.duration / 4)
    assert (top.x, top.y) == pytest.approx((0.0, 2 * radius), abs=1e-9)
    assert (top.vx, top.vy) == pytest.approx((-1.0, 0.0), abs=1e-9)
    assert top.yaw_rate == pytest.approx(1.5 / radius, rel=1e-9)
    bottom = traj.sample(3 * traj.duration / 4)
    assert (bottom.x, bottom.y) == pytest.approx((0.0, -2 * radius), abs=1e-9)
    assert bottom.yaw_rate == pytest.approx(-1.5 / radius, rel=1e-9)  # the lower lobe turns right


def test_figure_eight_curvature_is_continuous():
    traj = FigureEight(1.0, 1.0, 1.0)
    p = np.linspace(0.0, traj.duration * 0.999999, 20001)
    rate = np.array([traj.sample(t).yaw_rate for t in p])
    step = p[1] - p[0]
    # Lipschitz with the largest |yaw_accel|: no jump anywhere, including the crossing.
    bound = max(abs(traj.sample(t).yaw_accel) for t in p)
    assert np.max(np.abs(np.diff(rate))) <= 1.01 * bound * step


# --- path() -------------------------------------------------------------------------------------

@settings(max_examples=40, deadline=None)
@given(polyline_points, st.floats(0.05, 3.0))
def test_polyline_path_holds_every_vertex_and_respects_the_spacing(points, spacing):
    traj = Polyline(points, 1.0)
    path = traj.path(spacing)
    assert path.ndim == 2 and path.shape[1] == 2
    assert tuple(path[0]) == tuple(map(float, points[0]))
    assert tuple(path[-1]) == tuple(map(float, points[-1]))
    rows = {tuple(r) for r in path}
    for vertex in points:
        assert tuple(map(float, vertex)) in rows
    gaps = np.hypot(*np.diff(path, axis=0).T)
    assert np.all(gaps <= spacing * (1 + 1e-9))
    assert gaps.sum() == pytest.approx(traj.length, rel=1e-9)


@pytest.mark.parametrize('traj', [Circle(2.0, 1.5, 1.0), FigureEight(2.0, 1.0, 1.0)])
def test_smooth_path_is_on_the_curve_from_start_to_goal(traj):
    path = traj.path(0.05)
    assert tuple(path[0]) == pytest.approx(traj.start[:2], abs=1e-12)
    assert tuple(path[-1]) == pytest.approx(traj.goal, abs=1e-12)
    gaps = np.hypot(*np.diff(path, axis=0).T)
    assert np.all(gaps <= 0.05)
    assert gaps.sum() == pytest.approx(traj.length, rel=1e-3)
    if isinstance(traj, Circle):
        assert np.allclose(np.hypot(path[:, 0], path[:, 1] - 2.0), 2.0, atol=1e-12)
    else:
        assert np.all(np.abs(figure_eight_residual(path[:, 0], path[:, 1], 2.0)) < 1e-9)


def test_staircase_path_includes_the_corners():
    traj = staircase(20.0, 8, 1.0)
    rows = {tuple(r) for r in traj.path()}
    for corner in traj.corners():
        assert (corner.x, corner.y) in rows


# --- configuration ------------------------------------------------------------------------------

def test_schema_covers_exactly_the_keys_of_config_trajectory_yaml():
    given_values = load_parameter_files([str(CONFIG)], 'trajectory_generator')
    assert set(given_values) == {p.name for p in TRAJECTORY_SCHEMA}
    values = validate(TRAJECTORY_SCHEMA, given_values, 'trajectory_generator')
    # The defaults are the configured values: a node started without the file behaves the same.
    assert {p.name: p.default for p in TRAJECTORY_SCHEMA} == values
    assert all(p.description and (p.unit or p.type in ('string', 'integer')) for p in TRAJECTORY_SCHEMA)
    traj = make_trajectory(values)
    assert traj.name == values['trajectory']


@pytest.mark.parametrize('name, goal, length, corners', [
    ('sparse', (80.0, 80.0), 160.0, 7),
    ('dense', (12.0, 12.0), 24.0, 7),
    ('polyline', (0.0, 3.0), 4.0 + 3.0 + 4.0, 2),
    ('circle', (0.0, 0.0), 4 * math.pi, 0),
])
def test_make_trajectory_selects_by_name(name, goal, length, corners):
    values = validate(TRAJECTORY_SCHEMA, {'trajectory': name})
    traj = make_trajectory(values)
    assert traj.name == name
    assert traj.goal == pytest.approx(goal, abs=1e-9)
    assert traj.length == pytest.approx(length, rel=1e-12)
    assert len(traj.corners()) == corners


def test_make_trajectory_figure_eight_and_speed():
    traj = make_trajectory(validate(TRAJECTORY_SCHEMA, {'trajectory': 'figure_eight', 'speed': 0.5,
                                                        'figure_eight.laps': 2.0}))
    assert isinstance(traj, FigureEight)
    assert traj.duration == pytest.approx(traj.length / 0.5)
    assert np.linalg.norm(velocity(traj.sample(1.0))) == pytest.approx(0.5)


@pytest.mark.parametrize('waypoints, fragment', [
    ([0.0, 0.0, 1.0], 'even'),
    ([0.0, 0.0], 'at least 4'),
    ([], 'at least 4'),
    ([0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 2.0, 2.0], 'distinct'),
    ([0.0, 0.0, 0.0, 0.0], 'distinct'),
    ([0.0, 0.0, math.inf, 0.0], 'finite'),
])
def test_make_trajectory_names_the_bad_polyline_parameter(waypoints, fragment):
    values = validate(TRAJECTORY_SCHEMA, {'trajectory': 'polyline'})
    values['polyline.waypoints'] = waypoints
    with pytest.raises(ConfigError) as caught:
        make_trajectory(values)
    assert caught.value.parameter == 'polyline.waypoints'
    assert 'polyline.waypoints' in str(caught.value)
    assert fragment in str(caught.value)


@pytest.mark.parametrize('name, value', [('trajectory', 'spiral'), ('speed', 0.0), ('speed', -1.0),
                                         ('staircase.legs', 0), ('circle.radius', 0.0),
                                         ('figure_eight.laps', -1.0)])
def test_schema_refuses_bad_values_naming_the_parameter(name, value):
    with pytest.raises(ConfigError) as caught:
        make_trajectory({name: value})
    assert caught.value.parameter == name


# --- reference messages -------------------------------------------------------------------------

def test_reference_at_copies_the_sample_and_flags_the_end():
    traj = Circle(2.0, 1.0, 1.0)
    s = traj.sample(1.25)
    ref = reference_at(traj, 7.5, 1.25)
    assert (ref.stamp, ref.progress, ref.finished) == (7.5, 1.25, False)
    assert (ref.x, ref.y, ref.yaw, ref.vx, ref.vy, ref.yaw_rate, ref.ax, ref.ay, ref.yaw_accel) == (
        s.x, s.y, s.yaw, s.vx, s.vy, s.yaw_rate, s.ax, s.ay, s.yaw_accel)
    end = reference_at(traj, 20.0, traj.duration)
    assert end.finished and (end.vx, end.vy) == (0.0, 0.0)
    assert reference_at(traj, 30.0, traj.duration + 5.0).finished
    assert not reference_at(traj, 0.0, traj.duration - 1e-6).finished


def test_corner_and_sample_are_immutable():
    corner = staircase(3.0, 2, 1.0).corners()[0]
    assert isinstance(corner, Corner)
    with pytest.raises(AttributeError):
        corner.x = 1.0
    with pytest.raises(AttributeError):
        Circle(1.0, 1.0, 1.0).sample(0.0).x = 1.0


def test_the_core_does_not_import_rclpy():
    code = ('import sys, wmr_trajectory.trajectories, wmr_trajectory.geometry; '
            'sys.exit(1 if "rclpy" in sys.modules else 0)')
    assert subprocess.run([sys.executable, '-c', code], check=False).returncode == 0


def test_turn_heading_accelerates_then_brakes_at_alpha_over_a_window_centred_on_the_corner():
    """Corner at progress 2 (+x to +y, +pi/2), alpha 3 rad/s^2: h = sqrt((pi/2) / 3) s; at rate
    0.5 the window is [2 - 0.5 h, 2 + 0.5 h] of progress."""
    from wmr_trajectory.trajectories import reference_at, turn_half_time
    traj = Polyline([(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (4.0, 2.0)], 1.0)
    h = math.sqrt(math.pi / 6.0)
    assert turn_half_time(math.pi / 2, 3.0) == pytest.approx(h, rel=1e-15)
    r = 0.5
    start, end = 2.0 - r * h, 2.0 + r * h
    assert traj.turn_heading(start - 1e-6, r, 3.0) is None
    assert traj.turn_heading(end + 1e-6, r, 3.0) is None
    yaw, rate, accel = traj.turn_heading(start, r, 3.0)
    assert (yaw, rate) == (pytest.approx(0.0, abs=1e-12), pytest.approx(0.0, abs=1e-12))
    yaw, rate, accel = traj.turn_heading(2.0, r, 3.0)      # the corner: half the turn, fastest
    assert yaw == pytest.approx(math.pi / 4, abs=1e-12)
    assert rate == pytest.approx(3.0 * h / r, rel=1e-12)    # d phi / d progress = phi' / r
    tau = 0.25 * h                                          # braking, a quarter h before the end
    yaw, rate, accel = traj.turn_heading(end - r * tau, r, 3.0)
    assert yaw == pytest.approx(math.pi / 2 - 1.5 * tau ** 2, abs=1e-12)
    assert (rate, accel) == (pytest.approx(3.0 * tau / r), pytest.approx(-3.0 / r ** 2))
    # the right turn at (2, 2): +pi/2 back to 0, mirrored
    yaw, rate, accel = traj.turn_heading(4.0 - r * h + r * tau, r, 3.0)
    assert yaw == pytest.approx(math.pi / 2 - 1.5 * tau ** 2, abs=1e-12)
    assert (rate, accel) == (pytest.approx(-3.0 * tau / r), pytest.approx(-3.0 / r ** 2))
    # the reference at rate r: speed r, the heading's time derivatives those of the turn
    ref = reference_at(traj, 0.0, 2.0 - 0.1 * r, rate=r, corner_rate=r, alpha=3.0)
    assert (ref.vx, ref.vy) == (pytest.approx(r), pytest.approx(0.0))
    assert ref.yaw_rate == pytest.approx(3.0 * (h - 0.1)) and ref.yaw_accel == pytest.approx(3.0)
    # while the rate ramps at -3/s the acceleration along the path is -3 m/s^2 (speed 1 m/s)
    ref = reference_at(traj, 0.0, 1.0, rate=0.8, rate_dot=-3.0, corner_rate=r, alpha=3.0)
    assert (ref.vx, ref.ax, ref.yaw) == (pytest.approx(0.8), pytest.approx(-3.0), 0.0)
    # without a corner rate the reference is the trajectory's own, field for field
    assert reference_at(traj, 0.0, 2.0) == reference_at(traj, 0.0, 2.0, rate=1.0, rate_dot=0.0)
    assert reference_at(traj, 0.0, 2.0).yaw == pytest.approx(math.pi / 2)
