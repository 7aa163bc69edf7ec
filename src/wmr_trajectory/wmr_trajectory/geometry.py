"""Distances between points and a polyline (pure numpy, no rclpy), for the tracking metrics."""
from __future__ import annotations

from typing import Sequence

import numpy as np

# Upper bound on the number of point-segment pairs evaluated at once (memory: a few float64
# arrays of this many elements).
_PAIRS_PER_CHUNK = 1 << 20


def _as_points(array, what: str) -> np.ndarray:
    out = np.asarray(array, dtype=float)
    if out.ndim != 2 or out.shape[1] != 2:
        raise ValueError(f'{what} must have shape (N, 2) (got {out.shape})')
    return out


def _drop_straight_vertices(poly: np.ndarray) -> np.ndarray:
    """``poly`` without the interior vertices that continue straight on: a vertex b between a and
    c is dropped when it repeats a, or when b - a and c - b point the same way
    (|cross| <= 1e-12 |b - a| |c - b| and dot > 0). The union of the segments stays the same, up
    to rounding, so every distance does; a finely sampled staircase shrinks to its corners."""
    if len(poly) < 3:
        return poly
    step = np.diff(poly, axis=0)
    u, w = step[:-1], step[1:]
    cross = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    dot = np.einsum('ij,ij->i', u, w)
    norms = np.hypot(u[:, 0], u[:, 1]) * np.hypot(w[:, 0], w[:, 1])
    repeated = np.all(u == 0.0, axis=1)
    straight = (np.abs(cross) <= 1e-12 * norms) & (dot > 0.0)
    keep = np.ones(len(poly), dtype=bool)
    keep[1:-1] = ~(repeated | straight)
    return poly[keep]


def _closest_points(pts: np.ndarray, poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance (M,), arclength (M,)) of each point to the polyline ``poly`` (N >= 2 vertices,
    straight vertices already dropped): the distance is min over the segments [a, b] of
    |p - (a + t (b - a))| with t = clip((p - a).(b - a) / |b - a|^2, 0, 1), the arc length that
    of the closest point, from the first vertex. The points are processed in chunks so that the
    temporary arrays stay below about 2^20 elements whatever M and N are."""
    ax, ay = poly[:-1, 0], poly[:-1, 1]
    dx, dy = poly[1:, 0] - ax, poly[1:, 1] - ay
    length2 = dx * dx + dy * dy
    # A zero-length segment is its start point: t = 0 whatever the projection.
    inv_length2 = np.divide(1.0, length2, out=np.zeros_like(length2), where=length2 > 0.0)
    length = np.sqrt(length2)
    start = np.concatenate([[0.0], np.cumsum(length)[:-1]])
    dist = np.empty(len(pts))
    arc = np.empty(len(pts))
    chunk = max(1, _PAIRS_PER_CHUNK // len(ax))
    for lo in range(0, len(pts), chunk):
        p = pts[lo:lo + chunk]
        wx = p[:, 0:1] - ax  # (m, n): from each segment start to each point
        wy = p[:, 1:2] - ay
        t = wx * dx
        t += wy * dy
        t *= inv_length2
        np.clip(t, 0.0, 1.0, out=t)
        wx -= t * dx  # the offset from the closest point of each segment
        wy -= t * dy
        wx *= wx
        wy *= wy
        wx += wy  # squared distance to each segment
        best = np.argmin(wx, axis=1)
        rows = np.arange(len(p))
        dist[lo:lo + chunk] = np.sqrt(wx[rows, best])
        arc[lo:lo + chunk] = start[best] + t[rows, best] * length[best]
    return dist, arc


def distance_to_polyline(points, polyline) -> np.ndarray:
    """Euclidean distance of each point to a polyline.

    Parameters
    ----------
    points : array (M, 2) [m].
    polyline : array (N, 2) [m], N >= 1: the vertices; consecutive vertices are joined by
        straight segments (a single vertex is a point; repeated vertices are allowed).

    Returns
    -------
    array (M,) [m]: for each point, min over the segments [a, b] of |p - (a + t (b - a))| with
    t = clip((p - a).(b - a) / |b - a|^2, 0, 1). Vertices that continue a straight line are
    dropped first (the segments cover the same set), and the points are processed in chunks so
    that the temporary arrays stay below about 2^20 elements whatever M and N are.
    """
    pts = _as_points(points, 'points')
    poly = _as_points(polyline, 'polyline')
    if len(poly) == 0:
        raise ValueError('polyline must have at least one vertex')
    if len(poly) == 1:
        return np.hypot(pts[:, 0] - poly[0, 0], pts[:, 1] - poly[0, 1])
    return _closest_points(pts, _drop_straight_vertices(poly))[0]


def project_to_polyline(points, polyline) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point to a polyline and the arc length [m] (from the first vertex) of
    the closest point of the polyline, as in :func:`distance_to_polyline`.

    Returns (distance (M,), arclength (M,)).
    """
    pts = _as_points(points, 'points')
    poly = _drop_straight_vertices(_as_points(polyline, 'polyline'))
    if len(poly) < 2:
        raise ValueError('polyline must have at least two vertices')
    return _closest_points(pts, poly)


def corner_overshoot(points, polyline, corners: Sequence[Sequence[float]], window: float) -> list[float]:
    """For each corner, the largest distance to the polyline of the points around that corner.

    Parameters
    ----------
    points : array (M, 2) [m], e.g. the trajectory of P_c.
    polyline : array (N, 2) [m], the reference path.
    corners : sequence of (x, y) [m], points of the polyline.
    window : [m]: a point counts for a corner when the closest point of the polyline to it lies
        within ``window`` of the corner, measured along the polyline (so a point that cuts the
        corner counts however far it passes from the corner itself).

    Returns
    -------
    list of floats [m], one per corner: max of the distance to the polyline over the points around
    the corner, 0.0 when no point is.
    """
    pts = _as_points(points, 'points')
    centres = np.asarray(corners, dtype=float).reshape(-1, 2)
    if not window >= 0.0:
        raise ValueError(f'window must be >= 0 (got {window!r})')
    if not len(centres) or not len(pts):
        return [0.0] * len(centres)
    dist, arc = project_to_polyline(pts, polyline)
    _, corner_arc = project_to_polyline(centres, polyline)
    out = []
    for s in corner_arc:
        mask = np.abs(arc - s) <= window
        out.append(float(dist[mask].max()) if mask.any() else 0.0)
    return out
