"""Point-to-polyline distances against an independent per-segment formula and closed cases."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr_trajectory import geometry
from wmr_trajectory.geometry import corner_overshoot, distance_to_polyline


def brute_force(points, polyline):
    """Distance of each point to the polyline, one segment at a time in the segment's own frame:
    rotate so that the segment runs along +x from the origin; inside its span the distance is
    |local y|, outside it the distance to the nearer end point."""
    out = []
    for px, py in points:
        best = math.inf
        if len(polyline) == 1:
            best = math.hypot(px - polyline[0][0], py - polyline[0][1])
        for (ax, ay), (bx, by) in zip(polyline, polyline[1:]):
            length = math.hypot(bx - ax, by - ay)
            if length == 0.0:
                d = math.hypot(px - ax, py - ay)
            else:
                c, s = (bx - ax) / length, (by - ay) / length
                lx = c * (px - ax) + s * (py - ay)
                ly = -s * (px - ax) + c * (py - ay)
                if 0.0 <= lx <= length:
                    d = abs(ly)
                else:
                    d = min(math.hypot(px - ax, py - ay), math.hypot(px - bx, py - by))
            best = min(best, d)
        out.append(best)
    return np.array(out)


coordinate = st.floats(-20.0, 20.0, allow_nan=False)


def point_lists(lo, hi):
    return st.lists(st.tuples(coordinate, coordinate), min_size=lo, max_size=hi)


@settings(max_examples=100, deadline=None)
@given(point_lists(0, 30), point_lists(1, 12))
def test_distance_matches_the_per_segment_formula(points, polyline):
    got = distance_to_polyline(np.array(points, float).reshape(-1, 2), np.array(polyline, float))
    assert got.shape == (len(points),)
    np.testing.assert_allclose(got, brute_force(points, polyline), rtol=1e-9, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(point_lists(1, 40), point_lists(2, 12))
def test_chunked_evaluation_gives_the_same_distances(points, polyline):
    pts, poly = np.array(points, float), np.array(polyline, float)
    whole = distance_to_polyline(pts, poly)
    original = geometry._PAIRS_PER_CHUNK
    try:
        geometry._PAIRS_PER_CHUNK = 7  # a chunk of a single point
        chunked = distance_to_polyline(pts, poly)
    finally:
        geometry._PAIRS_PER_CHUNK = original
    np.testing.assert_array_equal(whole, chunked)


def staircase_vertices():
    return np.array([(0, 0), (3, 0), (3, 3), (6, 3), (6, 6)], float)


def test_points_on_the_path_are_at_distance_zero():
    poly = staircase_vertices()
    f = np.linspace(0.0, 1.0, 11)[:, None]
    on = np.vstack([a + f * (b - a) for a, b in zip(poly, poly[1:])])
    assert np.all(distance_to_polyline(on, poly) <= 1e-15)


@pytest.mark.parametrize('offset', [0.01, 0.3, 1.2])
def test_perpendicular_offset_is_the_distance(offset):
    poly = staircase_vertices()
    # Middle of the first leg (along +x), shifted down (away from the rest of the staircase).
    assert distance_to_polyline([[1.5, -offset]], poly)[0] == pytest.approx(offset, rel=1e-12)
    # Middle of the second leg (along +y), shifted right.
    assert distance_to_polyline([[3.0 + offset, 1.5]], poly)[0] == pytest.approx(offset, rel=1e-12)


def test_beyond_the_ends_the_distance_is_to_the_end_point():
    poly = np.array([(0.0, 0.0), (4.0, 0.0)])
    d = distance_to_polyline([[-3.0, 4.0], [7.0, -4.0], [2.0, 0.0]], poly)
    np.testing.assert_allclose(d, [5.0, 5.0, 0.0], rtol=1e-12)


def test_single_vertex_and_repeated_vertices():
    assert distance_to_polyline([[3.0, 4.0]], [[0.0, 0.0]])[0] == pytest.approx(5.0)
    poly = [[0.0, 0.0], [0.0, 0.0], [2.0, 0.0], [2.0, 0.0]]
    np.testing.assert_allclose(distance_to_polyline([[1.0, 1.0], [3.0, 0.0]], poly), [1.0, 1.0])


def test_no_points_and_bad_shapes():
    assert distance_to_polyline(np.empty((0, 2)), staircase_vertices()).shape == (0,)
    with pytest.raises(ValueError):
        distance_to_polyline(np.zeros((3, 3)), staircase_vertices())
    with pytest.raises(ValueError):
        distance_to_polyline(np.zeros((3, 2)), np.empty((0, 2)))


@settings(max_examples=50, deadline=None)
@given(point_lists(1, 30), st.integers(1, 6), st.floats(0.5, 5.0))
def test_finely_sampled_straight_legs_give_the_distance_to_the_legs(points, legs, leg):
    # A staircase sampled every 0.05 m (many collinear vertices) against its corners alone, both
    # by the independent formula.
    vertices = [(0.0, 0.0)]
    for k in range(legs):
        x, y = vertices[-1]
        vertices.append((x + leg, y) if k % 2 == 0 else (x, y + leg))
    fine = []
    for (ax, ay), (bx, by) in zip(vertices, vertices[1:]):
        n = math.ceil(leg / 0.05)
        fine += [(ax + (bx - ax) * i / n, ay + (by - ay) * i / n) for i in range(n)]
    fine.append(vertices[-1])
    got = distance_to_polyline(np.array(points), np.array(fine))
    np.testing.assert_allclose(got, brute_force(points, vertices), rtol=1e-9, atol=1e-9)


def test_a_path_that_turns_back_on_itself_keeps_its_far_end():
    # Along +x to 4, back to 1, on along the same line: the far end (4, 0) must stay.
    poly = np.array([(0.0, 0.0), (2.0, 0.0), (4.0, 0.0), (2.0, 0.0), (1.0, 0.0)])
    d = distance_to_polyline([[5.0, 0.0], [3.0, 1.0], [-1.0, 0.0]], poly)
    np.testing.assert_allclose(d, [1.0, 1.0, 1.0], rtol=1e-12)


def test_large_inputs_stay_within_memory_and_are_right():
    rng = np.random.default_rng(1)
    # A fine polyline along y = 0 from x = 0 to 100; points above it inside its span.
    poly = np.column_stack((np.linspace(0.0, 100.0, 5000), np.zeros(5000)))
    pts = np.column_stack((rng.uniform(0.0, 100.0, 20000), rng.uniform(-5.0, 5.0, 20000)))
    np.testing.assert_allclose(distance_to_polyline(pts, poly), np.abs(pts[:, 1]), rtol=1e-12, atol=1e-12)


def test_corner_overshoot_takes_the_worst_point_near_each_corner():
    poly = staircase_vertices()
    corners = [(3.0, 0.0), (3.0, 3.0), (6.0, 3.0)]
    points = np.array([
        (1.0, 0.0),     # on the path, near no corner within 1 m
        (3.3, 0.0),     # overshoot past the first corner: 0.3 m from the second leg
        (3.1, 0.5),     # 0.1 m from the second leg, within the first corner's window
        (2.8, 3.25),    # 0.25 m above the third leg's start, near the second corner
        (5.0, 3.0),     # on the path near the third corner
        (1.5, -2.0),    # far from the path and from every corner
    ])
    got = corner_overshoot(points, poly, corners, window=1.0)
    assert got == pytest.approx([0.3, math.hypot(0.2, 0.25), 0.0], abs=1e-12)
    # A window that holds no point gives 0.0.
    assert corner_overshoot(points, poly, [(20.0, 20.0)], window=1.0) == [0.0]
    assert corner_overshoot(points, poly, [], window=1.0) == []


def test_corner_overshoot_window_is_measured_along_the_path():
    poly = staircase_vertices()
    corner = [(3.0, 0.0)]
    # Cuts the corner: 1 m from both legs, its closest path points 1 m along the path from it.
    cutting = np.array([(2.0, 1.0)])
    assert corner_overshoot(cutting, poly, corner, window=1.0) == pytest.approx([1.0])
    assert corner_overshoot(cutting, poly, corner, window=0.6) == [0.0]
    # Off the first leg 2 m before the corner: its closest path point is 2 m from the corner.
    early = np.array([(1.0, 0.4)])
    assert corner_overshoot(early, poly, corner, window=1.5) == [0.0]
    assert corner_overshoot(early, poly, corner, window=2.0) == pytest.approx([0.4])
    # Past the corner, overshooting outward: closest path point is the corner itself.
    past = np.array([(3.5, -0.2)])
    assert corner_overshoot(past, poly, corner, window=0.1) == pytest.approx([math.hypot(0.5, 0.2)])
