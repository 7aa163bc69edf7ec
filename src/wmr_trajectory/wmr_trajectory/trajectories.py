"""Reference trajectories for the tracked point P_c (pure Python, no rclpy).

A trajectory maps the *progress* p (trajectory time in s: it advances with the clock while the
reference runs and stops while the reference is held) to a :class:`Sample`: the reference position
of P_c in ``odom``, its velocity and acceleration, the heading of the path tangent and that
heading's first and second time derivatives.

Trajectories provided:

* :class:`Polyline` -- straight segments run at constant speed; at a vertex the velocity
  direction jumps (a *corner*). :func:`staircase` builds the paper's Fig. 5 benchmarks from it.
* :class:`Circle` -- a circle run counter-clockwise at constant speed.
* :class:`FigureEight` -- a smooth (C-infinity) figure-eight run at constant speed.

:data:`TRAJECTORY_SCHEMA` declares the parameters of ``config/trajectory.yaml`` and
:func:`make_trajectory` builds the configured trajectory from their validated values.

``sample`` is called once per control step in Python loops, so it works on Python floats with
:mod:`math` and :mod:`bisect` and allocates no numpy arrays.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from bisect import bisect_right
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from wmr_common.conventions import Reference, Sample, wrap_angle
from wmr_common.params import DOUBLE, DOUBLE_ARRAY, INTEGER, STRING, ConfigError, Param, validate
from wmr_common.protocol import reference_finished

# Consecutive waypoints closer than this [m] count as the same point.
MIN_SEGMENT_LENGTH = 1e-9
# A heading change smaller than this [rad] at a vertex is not a corner (collinear segments).
MIN_CORNER_ANGLE = 1e-9

# Spacing of the poses of /reference_path along the path [m].
PATH_SPACING = 0.05

TRAJECTORY_NAMES = ('sparse', 'dense', 'polyline', 'circle', 'figure_eight')


class TrajectoryError(ValueError):
    """A trajectory was given geometrically meaningless input (see also ``ConfigError``)."""


TRAJECTORY_SCHEMA = (
    Param('trajectory', STRING, 'dense', 'reference to generate: sparse or dense = the staircases '
          'of Fig. 5 (legs alternating +x and +y), polyline = the waypoints below, circle or '
          'figure_eight = smooth closed curves starting at the origin heading +x',
          choices=TRAJECTORY_NAMES),
    Param('speed', DOUBLE, 1.0, 'constant speed of the reference point along the path '
          '(Sec. 4.2: 1 m/s)', 'm/s', low=0.0, low_open=True),
    Param('staircase.sparse_leg_length', DOUBLE, 20.0, 'length of each leg of the sparse '
          'staircase (Fig. 5a: 20 m)', 'm', low=0.0, low_open=True),
    Param('staircase.dense_leg_length', DOUBLE, 3.0, 'length of each leg of the dense '
          'staircase (Fig. 5b: 3 m)', 'm', low=0.0, low_open=True),
    Param('staircase.legs', INTEGER, 8, 'number of legs of either staircase, the first along +x '
          '(Fig. 5: 8)', low=1),
    Param('polyline.waypoints', DOUBLE_ARRAY, [0.0, 0.0, 4.0, 0.0, 4.0, 3.0, 0.0, 3.0],
          'vertices of the polyline as x0, y0, x1, y1, ... (at least two points, consecutive '
          'points distinct)', 'm'),
    Param('circle.radius', DOUBLE, 2.0, 'radius of the circle (centre (0, radius): starts at the '
          'origin heading +x, counter-clockwise)', 'm', low=0.0, low_open=True),
    Param('circle.laps', DOUBLE, 1.0, 'number of laps of the circle (may be fractional)',
          'laps', low=0.0, low_open=True),
    Param('figure_eight.radius', DOUBLE, 2.0, 'size of each lobe of the figure-eight: a lobe '
          'spans 2 radius across (x) and 2 radius high (y), like a circle of this radius', 'm',
          low=0.0, low_open=True),
    Param('figure_eight.laps', DOUBLE, 1.0, 'number of laps of the figure-eight (may be '
          'fractional)', 'laps', low=0.0, low_open=True),
    Param('rate_change', DOUBLE, 3.0, 'how fast the progress rate moves to the rate a rate reset '
          'sets (corner_rate, full_rate): progress seconds per second, per second; times the '
          'speed, the reference\'s acceleration along the path while its rate ramps', '1/s',
          low=0.0, low_open=True),
)


@dataclass(frozen=True)
class Corner:
    """A point of the path where the reference heading jumps.

    index: position of the corner in ``Trajectory.corners()`` (0 for the first corner);
    progress [s]: trajectory time at which the reference reaches the corner;
    x, y [m]: the corner in ``odom``;
    heading_before, heading_after [rad, in (-pi, pi]]: heading of the path tangent on the segment
    ending at, and on the segment starting at, the corner.
    """

    index: int
    progress: float
    x: float
    y: float
    heading_before: float
    heading_after: float

    @property
    def turn(self) -> float:
        """Signed heading change ``heading_after - heading_before`` wrapped into [-pi, pi) [rad]."""
        return wrap_angle(self.heading_after - self.heading_before)


class Trajectory(ABC):
    """A reference trajectory parametrised by progress p in [0, duration] s.

    Attributes: ``name``; ``duration`` [s], the progress at the end; ``length`` [m], the path
    length. For any progress ``sample`` clamps p to [0, duration]; from the end on (p >= duration)
    the sample is the goal at rest: velocity, acceleration and heading rates zero, yaw the final
    heading.
    """

    def __init__(self, name: str, duration: float, length: float, corners: Sequence[Corner] = ()):
        self.name = name
        self.duration = float(duration)
        self.length = float(length)
        self._corners = tuple(corners)
        self._corner_progress = [c.progress for c in self._corners]
        # rows progress, turn, heading before, heading after (turn_heading_at; lists, which
        # the plain Python function reads fastest; the batch kernel takes them as an array)
        self.corner_table = ([c.progress for c in self._corners], [c.turn for c in self._corners],
                             [c.heading_before for c in self._corners],
                             [c.heading_after for c in self._corners])

    @abstractmethod
    def sample(self, progress: float) -> Sample:
        """The reference at ``progress`` [s] (clamped to [0, duration])."""

    @abstractmethod
    def path(self, spacing: float = 0.05) -> np.ndarray:
        """The whole path as a polyline, shape (N, 2) [m], from the start to the goal, with
        consecutive points at most ``spacing`` [m] apart along the path and every vertex
        (corner) included exactly."""

    @property
    def start(self) -> tuple[float, float, float]:
        """(x [m], y [m], yaw [rad]) at progress 0."""
        s = self.sample(0.0)
        return s.x, s.y, s.yaw

    @property
    def goal(self) -> tuple[float, float]:
        """(x, y) [m] at the end of the trajectory."""
        s = self.sample(self.duration)
        return s.x, s.y

    def corners(self) -> list[Corner]:
        """The corners in order of progress (empty for a smooth curve)."""
        return list(self._corners)

    def next_corner(self, progress: float) -> Corner | None:
        """The first corner reached strictly after ``progress`` [s], or None (the look-ahead)."""
        i = bisect_right(self._corner_progress, progress)
        return self._corners[i] if i < len(self._corners) else None

    def last_corner(self, progress: float) -> Corner | None:
        """The last corner reached at or before ``progress`` [s], or None."""
        i = bisect_right(self._corner_progress, progress)
        return self._corners[i - 1] if i > 0 else None

    def turn_heading(self, progress: float, corner_rate: float,
                     alpha: float) -> tuple[float, float, float] | None:
        """The heading of the reference turning ahead of a corner (``corner_rate`` r > 0, angular
        acceleration ``alpha`` > 0), or None outside every corner's turn window.

        The turn of corner c (heading change D = ``c.turn``) takes 2 h seconds at rate r,
        h = :func:`turn_half_time` (D, alpha): it spans the progress window
        [c.progress - r h, c.progress + r h], centred on the corner. With tau = (p - c.progress + r h)
        / r the time into the turn, the heading accelerates at alpha for h, then brakes at alpha:
        phi = heading_before + sgn(D) alpha tau^2 / 2 (tau <= h), heading_after - sgn(D) alpha
        (2h - tau)^2 / 2 (tau > h). Returned: (phi wrapped, dphi/dp, d2phi/dp2), derivatives along
        the progress (at rate r they are the time derivatives divided by r and r^2).
        """
        inside, yaw, rate, accel = turn_heading_at(self.corner_table, progress, corner_rate, alpha)
        return (yaw, rate, accel) if inside else None

    def __repr__(self) -> str:
        return (f'{type(self).__name__}(name={self.name!r}, length={self.length:g} m, '
                f'duration={self.duration:g} s, corners={len(self._corners)})')


def search_right(values, x: float) -> int:
    """``bisect.bisect_right(values, x)`` for a sorted sequence: a list here, an array row in the
    batch kernel's compiled twins (which cannot call the ``bisect`` module)."""
    lo, hi = 0, len(values)
    while lo < hi:
        mid = (lo + hi) // 2
        if x < values[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


def turn_heading_at(corners, progress: float, corner_rate: float, alpha: float):
    """:meth:`Trajectory.turn_heading` on plain numbers (the batch kernel compiles it): ``corners``
    is ``Trajectory.corner_table`` (rows progress, turn, heading before, heading after). Returns
    (whether ``progress`` is in a turn window, phi, dphi/dp, d2phi/dp2), zeros outside."""
    reached = corners[0]
    i = search_right(reached, progress)  # corners reached: 0 .. i-1
    for c in (i - 1, i):  # the last corner reached, the next one
        if c < 0 or c >= len(reached):
            continue
        turn = corners[1][c]
        h = turn_half_time(turn, alpha)
        start = reached[c] - corner_rate * h
        if not start <= progress <= reached[c] + corner_rate * h:
            continue
        tau = (progress - start) / corner_rate
        sign = 1.0 if turn >= 0.0 else -1.0
        if tau <= h:
            yaw = corners[2][c] + sign * 0.5 * alpha * tau * tau
            rate, accel = sign * alpha * tau, sign * alpha
        else:
            rest = 2.0 * h - tau
            yaw = corners[3][c] - sign * 0.5 * alpha * rest * rest
            rate, accel = sign * alpha * rest, -sign * alpha
        return True, wrap_angle(yaw), rate / corner_rate, accel / (corner_rate * corner_rate)
    return False, 0.0, 0.0, 0.0


def turn_half_time(turn: float, alpha: float) -> float:
    """Half the time [s] of the fastest turn by ``turn`` [rad] from rest to rest under the angular
    acceleration ``alpha`` [rad/s^2]: accelerate for h, brake for h, h = sqrt(|turn| / alpha)
    (the 90-degree turn under 3 rad/s^2: h = 0.7236 s)."""
    return math.sqrt(abs(turn) / alpha)


def _check_positive(value: float, what: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise TrajectoryError(f'{what} must be a finite number > 0 (got {value!r})')
    return value


def _check_spacing(spacing: float) -> float:
    return _check_positive(spacing, 'path spacing')


class Polyline(Trajectory):
    """Straight segments through ``waypoints`` (shape (N, 2), N >= 2, [m]) at constant ``speed``
    [m/s].

    On segment i (from vertex i at progress t_i = s_i / speed, s_i the path length up to vertex i)
    the sample is ``vertex_i + speed (p - t_i) u_i`` with the unit direction u_i, velocity
    ``speed u_i``, yaw ``atan2(u_i)``, acceleration and heading rates zero. At a vertex the
    velocity direction jumps; the sample is right-continuous: at exactly a corner's progress it
    is at the corner with the new heading. Every vertex where the heading changes is a
    :class:`Corner`.

    Raises TrajectoryError for fewer than two points, non-finite coordinates, repeated consecutive
    points or a speed that is not > 0.
    """

    def __init__(self, waypoints, speed: float, name: str = 'polyline'):
        pts = np.asarray(waypoints, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
            raise TrajectoryError(f'waypoints must have shape (N, 2) with N >= 2 (got {pts.shape})')
        if not np.all(np.isfinite(pts)):
            raise TrajectoryError('waypoints must be finite')
        speed = _check_positive(speed, 'speed')
        xs = [float(v) for v in pts[:, 0]]
        ys = [float(v) for v in pts[:, 1]]
        lengths, ux, uy, headings = [], [], [], []
        for i in range(len(xs) - 1):
            dx, dy = xs[i + 1] - xs[i], ys[i + 1] - ys[i]
            seg = math.hypot(dx, dy)
            if seg < MIN_SEGMENT_LENGTH:
                raise TrajectoryError(f'waypoints {i} and {i + 1} coincide ({xs[i]:g}, {ys[i]:g}): '
                                      'consecutive points must be distinct')
            lengths.append(seg)
            ux.append(dx / seg)
            uy.append(dy / seg)
            headings.append(math.atan2(dy, dx))
        cumulative = [0.0]
        for seg in lengths:
            cumulative.append(cumulative[-1] + seg)
        self.speed = speed
        self.waypoints = pts.copy()
        self.waypoints.setflags(write=False)
        self._xs, self._ys = xs, ys
        self._ux, self._uy, self._headings = ux, uy, headings
        self._seg_lengths = lengths
        self._cumulative = cumulative
        self._t_start = [s / speed for s in cumulative[:-1]]  # progress at the start of each segment
        # rows t_start, x, y, ux, uy, heading of each segment (polyline_sample; lists, as the
        # corner table)
        self.segment_table = (self._t_start, xs[:-1], ys[:-1], ux, uy, headings)
        corners: list[Corner] = []
        for i in range(1, len(xs) - 1):
            before, after = headings[i - 1], headings[i]
            if abs(wrap_angle(after - before)) > MIN_CORNER_ANGLE:
                corners.append(Corner(len(corners), self._t_start[i], xs[i], ys[i], before, after))
        super().__init__(name, cumulative[-1] / speed, cumulative[-1], corners)

    def sample(self, progress: float) -> Sample:
        return Sample(*polyline_sample(self.segment_table, self._xs[-1], self._ys[-1],
                                       self._headings[-1], self.speed, self.duration, progress))

    @property
    def start(self) -> tuple[float, float, float]:
        return self._xs[0], self._ys[0], self._headings[0]

    @property
    def goal(self) -> tuple[float, float]:
        return self._xs[-1], self._ys[-1]

    def path(self, spacing: float = 0.05) -> np.ndarray:
        spacing = _check_spacing(spacing)
        pieces = []
        for i, seg in enumerate(self._seg_lengths):
            n = max(1, math.ceil(seg / spacing - 1e-9))
            f = np.arange(n) / n
            pieces.append(np.column_stack((self._xs[i] + f * (self._xs[i + 1] - self._xs[i]),
                                           self._ys[i] + f * (self._ys[i + 1] - self._ys[i]))))
        pieces.append(np.array([[self._xs[-1], self._ys[-1]]]))
        return np.vstack(pieces)


def polyline_sample(segments, end_x: float, end_y: float, end_yaw: float, speed: float,
                    duration: float, progress: float):
    """:meth:`Polyline.sample` on plain numbers (the batch kernel compiles it): ``segments`` is
    ``Polyline.segment_table``; the 9 fields of the :class:`Sample`."""
    if reference_finished(progress, duration):
        return end_x, end_y, end_yaw, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if progress < 0.0:
        progress = 0.0
    i = search_right(segments[0], progress) - 1
    along = speed * (progress - segments[0][i])
    ux, uy = segments[3][i], segments[4][i]
    return (segments[1][i] + along * ux, segments[2][i] + along * uy, segments[5][i],
            speed * ux, speed * uy, 0.0, 0.0, 0.0, 0.0)


def staircase(leg_length: float, legs: int, speed: float, name: str = 'staircase') -> Polyline:
    """The staircase of the paper's Fig. 5 as a :class:`Polyline`: from the origin, ``legs`` legs
    of ``leg_length`` [m] alternating +x and +y (the first along +x), run at ``speed`` [m/s].

    Fig. 5a (sparse): 8 legs of 20 m, 160 m, goal (80, 80); Fig. 5b (dense): 8 legs of 3 m, 24 m,
    goal (12, 12).
    """
    leg_length = _check_positive(leg_length, 'leg_length')
    if isinstance(legs, bool) or int(legs) != legs or legs < 1:
        raise TrajectoryError(f'legs must be an integer >= 1 (got {legs!r})')
    points = [(0.0, 0.0)]
    x = y = 0.0
    for k in range(int(legs)):
        if k % 2 == 0:
            x += leg_length
        else:
            y += leg_length
        points.append((x, y))
    return Polyline(points, speed, name)


class Circle(Trajectory):
    """A circle of ``radius`` [m] run ``laps`` times counter-clockwise at ``speed`` [m/s], starting
    at the origin heading +x (centre (0, radius)).

    With theta = speed p / radius: position ``radius (sin theta, 1 - cos theta)``, velocity
    ``speed (cos theta, sin theta)``, centripetal acceleration ``speed^2 / radius (-sin theta,
    cos theta)``, yaw theta (wrapped), yaw rate ``speed / radius``, yaw acceleration 0.
    """

    def __init__(self, radius: float, laps: float, speed: float, name: str = 'circle'):
        self.radius = _check_positive(radius, 'radius')
        self.laps = _check_positive(laps, 'laps')
        self.speed = _check_positive(speed, 'speed')
        length = 2.0 * math.pi * self.radius * self.laps
        self._rate = self.speed / self.radius
        super().__init__(name, length / self.speed, length)
        theta = self._rate * self.duration
        self._end = (self.radius * math.sin(theta), self.radius * (1.0 - math.cos(theta)),
                     math.atan2(math.sin(theta), math.cos(theta)))

    def sample(self, progress: float) -> Sample:
        return Sample(*circle_sample(self.radius, self.speed, self._rate, *self._end,
                                     self.duration, progress))

    @property
    def goal(self) -> tuple[float, float]:
        return self._end[0], self._end[1]

    def path(self, spacing: float = 0.05) -> np.ndarray:
        spacing = _check_spacing(spacing)
        n = max(1, math.ceil(self.length / spacing - 1e-9))
        theta = np.linspace(0.0, self._rate * self.duration, n + 1)
        out = np.column_stack((self.radius * np.sin(theta), self.radius * (1.0 - np.cos(theta))))
        out[-1] = self._end[:2]
        return out


def circle_sample(radius: float, speed: float, rate: float, end_x: float, end_y: float,
                  end_yaw: float, duration: float, progress: float):
    """:meth:`Circle.sample` on plain numbers (the batch kernel compiles it): the 9 fields of the
    :class:`Sample`."""
    if reference_finished(progress, duration):
        return end_x, end_y, end_yaw, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if progress < 0.0:
        progress = 0.0
    theta = rate * progress
    c, s = math.cos(theta), math.sin(theta)
    a = speed * rate
    return (radius * s, radius * (1.0 - c), math.atan2(s, c), speed * c, speed * s, rate,
            -a * s, a * c, 0.0)


# Gauss-Legendre rule on [-1, 1] for the arc-length integrals of FigureEight.
_GL_NODES, _GL_WEIGHTS = (tuple(float(v) for v in a) for a in np.polynomial.legendre.leggauss(8))


class FigureEight(Trajectory):
    """A smooth figure-eight through the origin, run ``laps`` times at constant ``speed`` [m/s].

    The curve, with R = ``radius`` [m] and parameter u in [0, 2 pi) per lap::

        x(u) = R sin(2u),   y(u) = 2 R sin(u)^3 = R (3 sin u - sin 3u) / 2

    starts at the origin heading +x, runs the upper lobe counter-clockwise, crosses the origin
    again heading +x (an inflection point: curvature 0 there) and runs the lower lobe clockwise.
    Each lobe spans x in [-R, R] and 2R in y, like a circle of radius R; the curvature is
    continuous everywhere (unlike two circles joined at the origin), 1.5 / R at the far end of a
    lobe and at most about 1.91 / R (lateral acceleration at most about 1.91 speed^2 / R).

    The curve is reparametrised by arc length s = speed p: a table of s(u) (Gauss-Legendre
    quadrature of |r'(u)| over a fine grid of u) gives a first guess of u(s), which Newton's method
    on s(u) - s refines to rounding precision, so that the reported velocity, acceleration and yaw
    rates are the exact derivatives of the reported position:
    velocity ``speed r'/|r'|``, acceleration ``speed^2 (r'' - (r'.r''/|r'|^2) r') / |r'|^2``,
    yaw ``atan2(y', x')``, yaw rate ``speed kappa`` with ``kappa = (x'y'' - y'x'') / |r'|^3``,
    yaw acceleration ``speed^2 (dkappa/du) / |r'|``.
    """

    TABLE_INTERVALS = 512  # intervals of u per lap in the arc-length table

    def __init__(self, radius: float, laps: float, speed: float, name: str = 'figure_eight'):
        self.radius = _check_positive(radius, 'radius')
        self.laps = _check_positive(laps, 'laps')
        self.speed = _check_positive(speed, 'speed')
        n = self.TABLE_INTERVALS
        self._h = 2.0 * math.pi / n
        self._u_nodes = [k * self._h for k in range(n + 1)]
        s_nodes = [0.0]
        for k in range(n):
            s_nodes.append(s_nodes[-1] + self._arc(self._u_nodes[k], self._u_nodes[k + 1]))
        self._s_nodes = s_nodes
        self.lap_length = s_nodes[-1]
        whole = math.floor(self.laps)
        u_end = 2.0 * math.pi * self.laps
        length = whole * self.lap_length + self._arc_from_zero(u_end - 2.0 * math.pi * whole)
        super().__init__(name, length / self.speed, length)
        self._u_end = u_end
        x, y, dx, dy = self._point(u_end)
        self._end = (x, y, math.atan2(dy, dx))

    # Curve and its derivatives with respect to u.
    def _speed_u(self, u: float) -> float:
        s, c = math.sin(u), math.cos(u)
        return self.radius * math.hypot(2.0 * math.cos(2.0 * u), 6.0 * s * s * c)

    def _point(self, u: float) -> tuple[float, float, float, float]:
        """(x, y, dx/du, dy/du) at parameter u."""
        s, c = math.sin(u), math.cos(u)
        r = self.radius
        return (r * math.sin(2.0 * u), 2.0 * r * s * s * s,
                2.0 * r * math.cos(2.0 * u), 6.0 * r * s * s * c)

    def _arc(self, u0: float, u1: float) -> float:
        """Arc length between parameters u0 and u1 (Gauss-Legendre quadrature) [m]."""
        half, mid = 0.5 * (u1 - u0), 0.5 * (u1 + u0)
        return half * sum(w * self._speed_u(mid + half * x) for x, w in zip(_GL_NODES, _GL_WEIGHTS))

    def _arc_from_zero(self, u: float) -> float:
        """Arc length from parameter 0 to u, u in [0, 2 pi] (within one lap) [m]."""
        k = min(int(u / self._h), self.TABLE_INTERVALS - 1)
        return self._s_nodes[k] + self._arc(self._u_nodes[k], u)

    def _parameter_at(self, s: float) -> float:
        """The curve parameter u at arc length s in [0, length] [m]."""
        lap = math.floor(s / self.lap_length)
        rest = s - lap * self.lap_length
        if rest < 0.0:
            rest = 0.0
        elif rest > self.lap_length:
            rest = self.lap_length
        k = bisect_right(self._s_nodes, rest) - 1
        k = min(max(k, 0), self.TABLE_INTERVALS - 1)
        s0, s1 = self._s_nodes[k], self._s_nodes[k + 1]
        u0 = self._u_nodes[k]
        u = u0 + self._h * (rest - s0) / (s1 - s0)
        for _ in range(4):
            step = (s0 + self._arc(u0, u) - rest) / self._speed_u(u)
            u -= step
            if abs(step) < 1e-15:
                break
        return 2.0 * math.pi * lap + u

    def sample(self, progress: float) -> Sample:
        if reference_finished(progress, self.duration):
            return Sample.at_rest(*self._end)
        if progress < 0.0:
            progress = 0.0
        u = self._parameter_at(self.speed * progress)
        r = self.radius
        sn, cs = math.sin(u), math.cos(u)
        s2, c2 = math.sin(2.0 * u), math.cos(2.0 * u)
        x, y = r * s2, 2.0 * r * sn * sn * sn
        x1, y1 = 2.0 * r * c2, 6.0 * r * sn * sn * cs
        x2, y2 = -4.0 * r * s2, 6.0 * r * sn * (2.0 * cs * cs - sn * sn)
        x3, y3 = -8.0 * r * c2, 6.0 * r * cs * (2.0 * cs * cs - 7.0 * sn * sn)
        g2 = x1 * x1 + y1 * y1
        g = math.sqrt(g2)
        dot = x1 * x2 + y1 * y2
        cross = x1 * y2 - y1 * x2
        v = self.speed
        kappa = cross / (g2 * g)
        dkappa_du = (x1 * y3 - y1 * x3) / (g2 * g) - 3.0 * cross * dot / (g2 * g2 * g)
        acc = v * v / g2
        return Sample(x, y, math.atan2(y1, x1), v * x1 / g, v * y1 / g, v * kappa,
                      acc * (x2 - dot / g2 * x1), acc * (y2 - dot / g2 * y1),
                      v * v * dkappa_du / g)

    @property
    def goal(self) -> tuple[float, float]:
        return self._end[0], self._end[1]

    def path(self, spacing: float = 0.05) -> np.ndarray:
        spacing = _check_spacing(spacing)
        n = max(1, math.ceil(self.length / spacing - 1e-9))
        out = np.empty((n + 1, 2))
        for i in range(n):
            x, y, _, _ = self._point(self._parameter_at(self.length * i / n))
            out[i] = x, y
        out[n] = self._end[:2]
        return out


def _waypoints(values: Sequence[float]) -> np.ndarray:
    name = 'polyline.waypoints'
    flat = list(values) if values is not None else []
    if len(flat) < 4 or len(flat) % 2:
        raise ConfigError(name, 'must hold x0, y0, x1, y1, ...: an even number of values, at '
                                f'least 4 (got {len(flat)})')
    if not all(math.isfinite(v) for v in flat):
        raise ConfigError(name, 'must be finite numbers')
    points = np.asarray(flat, dtype=float).reshape(-1, 2)
    for i in range(len(points) - 1):
        if math.hypot(*(points[i + 1] - points[i])) < MIN_SEGMENT_LENGTH:
            raise ConfigError(name, f'points {i} and {i + 1} coincide at ({points[i][0]:g}, '
                                    f'{points[i][1]:g}): consecutive points must be distinct')
    return points


def make_trajectory(values: Mapping[str, Any]) -> Trajectory:
    """The trajectory configured by ``values`` (parameter name -> value, as returned by
    ``validate(TRAJECTORY_SCHEMA, ...)``; names outside the schema are ignored, missing names
    take their defaults).

    Raises ConfigError naming the parameter for an invalid value (for example
    ``polyline.waypoints`` with an odd number of values or repeated consecutive points).
    """
    known = {p.name for p in TRAJECTORY_SCHEMA}
    v = validate(TRAJECTORY_SCHEMA, {k: val for k, val in values.items() if k in known})
    kind, speed = v['trajectory'], v['speed']
    if kind == 'sparse':
        return staircase(v['staircase.sparse_leg_length'], v['staircase.legs'], speed, 'sparse')
    if kind == 'dense':
        return staircase(v['staircase.dense_leg_length'], v['staircase.legs'], speed, 'dense')
    if kind == 'polyline':
        return Polyline(_waypoints(v['polyline.waypoints']), speed, 'polyline')
    if kind == 'circle':
        return Circle(v['circle.radius'], v['circle.laps'], speed, 'circle')
    return FigureEight(v['figure_eight.radius'], v['figure_eight.laps'], speed, 'figure_eight')


def reference_path_points(traj: Trajectory) -> np.ndarray:
    """The positions (N, 2) [m] of the poses of /reference_path: the path every ``PATH_SPACING``
    and at every corner, the last one the goal (what a path follower reads from that topic)."""
    points = np.array(traj.path(PATH_SPACING), dtype=float)
    points[-1] = traj.goal
    return points


def rated_sample(x, y, yaw, vx, vy, yaw_rate, ax, ay, yaw_accel, rate: float, rate_dot: float):
    """A sample's fields (derivatives along the progress) as time derivatives when the progress
    runs at ``rate`` with slope ``rate_dot``: velocity v' r, acceleration a' r^2 + v' r_dot, the
    heading's likewise (the chain rule; the batch kernel compiles it)."""
    r2 = rate * rate
    return (x, y, yaw, vx * rate, vy * rate, yaw_rate * rate, ax * r2 + vx * rate_dot,
            ay * r2 + vy * rate_dot, yaw_accel * r2 + yaw_rate * rate_dot)


def reference_at(traj: Trajectory, stamp: float, progress: float, held: bool = False,
                 rate: float = 1.0, rate_dot: float = 0.0, corner_rate: float | None = None,
                 alpha: float | None = None) -> Reference:
    """The :class:`~wmr_common.conventions.Reference` at time ``stamp`` [s] for ``progress`` [s]:
    every field from ``traj.sample(progress)``; ``finished`` once progress has reached the end
    (:func:`wmr_common.protocol.reference_finished`, the rule every role applies).

    While the reference is ``held`` its progress does not advance with time, so its time
    derivatives are zero: the pose (and heading) of ``progress`` with zero velocity, heading rate
    and acceleration.

    With a ``corner_rate`` (a rate reset, ``wmr_common.protocol``) the heading within a corner's
    turn window is :meth:`Trajectory.turn_heading` (``alpha``: the angular-acceleration limit),
    and the progress runs at ``rate`` with slope ``rate_dot`` [1/s]: the time derivatives are
    those along the progress scaled by the chain rule, velocity v' r, acceleration a' r^2 + v' r_dot
    (likewise the heading's). At rate 1 without a corner rate the sample is the trajectory's own,
    as for every other scheme."""
    s = traj.sample(progress)
    finished = reference_finished(progress, traj.duration)
    if held or corner_rate is not None or rate != 1.0 or rate_dot != 0.0:
        s = Sample(*reference_at_fields(
            (s.x, s.y, s.yaw, s.vx, s.vy, s.yaw_rate, s.ax, s.ay, s.yaw_accel), traj.corner_table,
            progress, finished, held, rate, rate_dot,
            math.nan if corner_rate is None else corner_rate,
            math.nan if alpha is None else alpha))
    return Reference.from_sample(s, stamp=stamp, progress=progress, finished=finished)


def reference_at_fields(s, corners, progress: float, finished: bool, held: bool, rate: float,
                     rate_dot: float, corner_rate: float, alpha: float):
    """:func:`reference_at`'s fields on plain numbers (the batch kernel compiles it): ``s`` the
    sample's 9 fields at ``progress``, ``corners`` the trajectory's ``corner_table``,
    ``corner_rate`` NaN for none."""
    if held:
        return s[0], s[1], s[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    has_rate = not math.isnan(corner_rate)
    if not (has_rate or rate != 1.0 or rate_dot != 0.0):
        return s
    yaw, yaw_rate, yaw_accel = s[2], s[5], s[8]
    if has_rate and not finished:
        inside, t_yaw, t_rate, t_accel = turn_heading_at(corners, progress, corner_rate, alpha)
        if inside:
            yaw, yaw_rate, yaw_accel = t_yaw, t_rate, t_accel
    return rated_sample(s[0], s[1], yaw, s[3], s[4], yaw_rate, s[6], s[7], yaw_accel, rate,
                        rate_dot)
