"""The Nav2 peer: Nav2's Rotation Shim controller around Regulated Pure Pursuit (RPP), a kinematic
path follower, driven on the dynamic model through an inner loop on (v, omega).

It follows the path geometry (``/reference_path``), not the time-stamped reference. The algorithm
is that of the Nav2 sources (ros-navigation/navigation2, branch ``jazzy``), function for function:

* ``nav2_rotation_shim_controller/src/nav2_rotation_shim_controller.cpp``:
  ``RotationShimController::computeVelocityCommands`` -> :meth:`RotationShim.engaged` (while a new
  plan has not been handed on: rotate in place when the heading error to the sampled path point
  exceeds ``angular_dist_threshold``, or, while rotating, ``angular_disengage_threshold``);
  ``getSampledPathPt`` -> :func:`sampled_point`; ``computeRotateToHeadingCommand`` ->
  :func:`rotate_to_heading` (the rotation speed within ``max_angular_accel * dt`` of the measured
  one and at most sqrt(2 alpha |e|), so that it can stop at the heading);
* ``nav2_regulated_pure_pursuit_controller/src/regulated_pure_pursuit_controller.cpp``:
  ``getLookAheadDistance`` -> :func:`lookahead_distance`; ``getLookAheadPoint`` and
  ``circleSegmentIntersection`` -> :func:`lookahead_point`; ``calculateCurvature`` ->
  :func:`curvature` (2 y / L^2 in the robot frame); ``applyConstraints`` -> :func:`regulated_speed`
  with ``regulation_functions.hpp`` ``curvatureConstraint`` and ``approachVelocityConstraint``
  (:func:`curvature_constraint`, :func:`approach_constraint`); the angular speed is
  ``linear_vel * curvature``; ``shouldRotateToGoalHeading``, ``shouldRotateToPath`` and
  ``rotateToHeading`` (RPP's own rotation in place, ``use_rotate_to_heading``) ->
  :func:`rpp_rotation` and the shim's rotation law with RPP's speed;
* ``nav2_regulated_pure_pursuit_controller/src/path_handler.cpp`` ``transformGlobalPlan`` ->
  :meth:`Route.local_plan` (closest pose within ``max_robot_pose_search_dist`` of the pruned plan,
  the plan pruned behind it, the poses within the local costmap's half extent, in the robot frame);
* ``nav2_controller/plugins/simple_goal_checker.cpp`` ``SimpleGoalChecker::isGoalReached``
  (stateful): once P_o is within ``xy_goal_tolerance`` of the goal and the heading within
  ``yaw_goal_tolerance`` the controller server stops commanding motion (zero twist).

As in Nav2, the controller runs at ``controller_frequency`` (the controller server's loop) and holds
its twist in between; a new plan reaches it at ``plan_update_frequency`` (the default behaviour
tree's replanning rate): the route from the robot's position on, which re-arms the shim (Nav2's
``setPlan`` sets ``path_updated_``).

The inner loop (an addition: Nav2 hands the twist to a base controller) makes (v, omega) follow the
held command (v_c, omega_c) as a first-order system, v' = (v_c - v) / T_v,
omega' = (omega_c - omega) / T_omega, through the same limits and the same torque map (eq. 6 of the
nominal model, disturbance compensation) as the paper's controllers
(``wmr_controllers.controllers.VelocityLoop``).
Without friction, compensation and active limits, and at omega = 0, one control period T takes
v to v + (T / T_v) (v_c - v) exactly (the model's Coriolis term vanishes), so a step in v_c gives
v_k = v_c (1 - (1 - T / T_v)^k).

Lyapunov function (what the supervisor reports as ``V.<mode>``; no proof of decrease is claimed):
V = e_d^2 / 2 + (1 - cos e_psi) + (T_v e_v)^2 / 2 + (T_omega e_omega)^2 / 2, with e_d the distance
of P_o from the route near the pruned plan, e_psi the heading error to the route's segment there,
and (e_v, e_omega) = (v_c - v, omega_c - omega) the inner loop's error. It is zero exactly when
the robot is on the route, aligned with it and moving as commanded; at the goal at rest (command
zero) only the path terms remain. The terms are lengths squared [m^2] and angles, as the paper's
V~_1 and V~_2 (1 - cos of the heading error, half the squared position error).

The twist is a function of the /odom sequence at the controller's ticks, so the supervisor's copy
(for V, fed every step) and the node's core (fed the steps it answers) hold the same twist in a
one-mode scheme. In an automaton that switches the peer off and on again the node's core misses
the ticks while it is disabled and the copy does not: V is then the copy's, not the node's.

The whole step -- the goal checker, the shim, RPP, the route, V and the inner loop -- is one
compiled function, :func:`nav2_peer_control`, of the kind's row (``NP_*`` after the inner loop's
``core.CP_*``), its state row (``NS_*``: the ticks, the pruned route, the held twist, the shim's and
the goal checker's flags) and the path table (``core.path_table``): the controller node, the
supervisor's copy, the offline runner and the batch runner's kernel run the same machine code
(``wmr_controllers.interface``, a step with a state). The helpers named above keep their Python
signatures over the same compiled rules, for the tests and for reading.

Parameters with one home elsewhere: the maximum speed (RPP ``desired_linear_vel``) is
``limits.max_speed`` and the shim's ``max_angular_accel`` is ``limits.max_angular_accel``
(config/robot.yaml). docs/results.md, "The Nav2 peer", lists every value with its Nav2 default.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from wmr_common.conventions import Measurement, Reference
from wmr_common.numeric import jit, wrap
from wmr_common.params import BOOL, DOUBLE, ConfigError, Param
from wmr_common.shared import Limits, RobotParams
from wmr_controllers import core
from wmr_controllers.controllers import VELOCITY_LOOP_SCHEMA, VelocityLoop
from wmr_controllers.core import CP_SIZE, M_OMEGA, M_V, M_X, M_Y, M_YAW, path_table, velocity_loop
from wmr_controllers.interface import Controller

# The kind's own columns of its row, after core.controller_params' (those of its inner loop): the
# inner loop's time constants, the controller and plan periods [ns], the goal checker, the path
# handler, the shim, RPP.
(NP_TV, NP_TW, NP_TICK_NS, NP_PLAN_NS, NP_XY_TOL, NP_YAW_TOL, NP_SEARCH, NP_EXTENT,
 NP_SHIM_DIST, NP_SHIM_DISENGAGE, NP_SHIM_FORWARD, NP_SHIM_RATE, NP_SHIM_ACCEL,
 NP_VEL, NP_LOOKAHEAD, NP_MIN_LOOKAHEAD, NP_MAX_LOOKAHEAD, NP_LOOKAHEAD_TIME, NP_SCALED_LOOKAHEAD,
 NP_REGULATED, NP_MIN_RADIUS, NP_MIN_SPEED, NP_MIN_APPROACH, NP_APPROACH_DIST,
 NP_ROTATE, NP_ROTATE_MIN_ANGLE, NP_ROTATE_RATE, NP_ROTATE_ACCEL) = range(CP_SIZE, CP_SIZE + 28)
NP_SIZE = CP_SIZE + 28

# The kind's state (one float64 row): the controller tick and plan of the held twist (-1: none),
# the route's pruned begin, the held twist, the goal checker (goal reached, position reached), the
# carrot at the goal (RPP, until the next plan), the shim's path_updated and in_rotation, and
# whether the held twist is a rotation in place.
(NS_TICK, NS_PLAN, NS_BEGIN, NS_VC, NS_WC, NS_GOAL, NS_XY, NS_CARROT_AT_GOAL, NS_PATH_UPDATED,
 NS_IN_ROTATION, NS_ROTATING) = range(11)
NS_SIZE = 11


def initial_state() -> np.ndarray:
    """The state row before the first step: no tick, no plan, the route unpruned, zero twist."""
    state = np.zeros(NS_SIZE)
    state[NS_TICK] = state[NS_PLAN] = -1.0
    return state


# --- Rotation Shim ------------------------------------------------------------------------------
@dataclass(frozen=True)
class ShimParams:
    angular_dist_threshold: float = 0.785        # rad
    angular_disengage_threshold: float = 0.3925  # rad
    forward_sampling_distance: float = 0.5       # m
    rotate_to_heading_angular_vel: float = 1.8   # rad/s
    max_angular_accel: float = 3.2               # rad/s^2


@jit
def _sampled_index(plan, distance):
    """The index of ``getSampledPathPt``'s pose: the first after the first that is at least
    ``distance`` from the first, else the last."""
    for i in range(1, plan.shape[0]):
        if math.hypot(plan[i, 0] - plan[0, 0], plan[i, 1] - plan[0, 1]) >= distance:
            return i
    return plan.shape[0] - 1


def sampled_point(plan: np.ndarray, distance: float) -> np.ndarray:
    """``getSampledPathPt``: the first pose of ``plan`` (N, 2) after the first that is at least
    ``distance`` from the first (Euclidean), else the last pose."""
    plan = np.asarray(plan, dtype=float)
    if len(plan) < 2:
        raise ValueError('a plan of fewer than two poses has no sampled point')
    return plan[_sampled_index(plan, distance)]


@jit
def _rotate(angle, omega, rate, accel, dt):
    sign = 1.0 if angle > 0.0 else -1.0
    w = min(max(sign * rate, omega - accel * dt), omega + accel * dt)
    stop = math.sqrt(2.0 * accel * abs(angle))
    return sign * stop if abs(w) > stop else w


def rotate_to_heading(angle: float, omega: float, p: ShimParams, dt: float) -> float:
    """``computeRotateToHeadingCommand`` (closed loop): the rotation speed [rad/s] towards a
    heading ``angle`` [rad] away, given the measured ``omega`` [rad/s] and the control period
    ``dt`` [s]: ``rotate_to_heading_angular_vel`` towards the heading, within
    ``max_angular_accel * dt`` of ``omega``, and at most sqrt(2 max_angular_accel |angle|)."""
    return _rotate(angle, omega, p.rotate_to_heading_angular_vel, p.max_angular_accel, dt)


@jit
def _engaged(st, angle, engage, disengage):
    """The shim's decision on the state row ``st`` (``NS_PATH_UPDATED``, ``NS_IN_ROTATION``)."""
    if st[NS_PATH_UPDATED] != 0.0:
        threshold = disengage if st[NS_IN_ROTATION] != 0.0 else engage
        if abs(angle) > threshold:
            st[NS_IN_ROTATION] = 1.0
            return True
        st[NS_PATH_UPDATED] = 0.0
    st[NS_IN_ROTATION] = 0.0
    return False


class RotationShim:
    """The shim's state: ``path_updated`` (a new plan not yet handed on to RPP) and
    ``in_rotation`` (it is rotating: the disengage threshold applies)."""

    def __init__(self, p: ShimParams):
        self.p = p
        self.state = initial_state()

    @property
    def path_updated(self) -> bool:
        return bool(self.state[NS_PATH_UPDATED])

    @property
    def in_rotation(self) -> bool:
        return bool(self.state[NS_IN_ROTATION])

    def new_plan(self) -> None:
        """``setPlan`` (rotate_to_heading_once false): every new plan is checked."""
        self.state[NS_PATH_UPDATED] = 1.0

    def engaged(self, angle: float) -> bool:
        """Whether the shim rotates this cycle, given the heading error ``angle`` [rad] to the
        sampled point of the plan; keeps the hysteresis of ``computeVelocityCommands``."""
        return bool(_engaged(self.state, angle, self.p.angular_dist_threshold,
                             self.p.angular_disengage_threshold))


# --- Regulated Pure Pursuit ---------------------------------------------------------------------
@dataclass(frozen=True)
class RppParams:
    desired_linear_vel: float = 0.5                 # m/s
    lookahead_dist: float = 0.6                     # m
    min_lookahead_dist: float = 0.3                 # m
    max_lookahead_dist: float = 0.9                 # m
    lookahead_time: float = 1.5                     # s
    use_velocity_scaled_lookahead_dist: bool = False
    use_regulated_linear_velocity_scaling: bool = True
    regulated_linear_scaling_min_radius: float = 0.9  # m
    regulated_linear_scaling_min_speed: float = 0.25  # m/s
    min_approach_linear_velocity: float = 0.05        # m/s
    approach_velocity_scaling_dist: float = 0.6       # m
    use_rotate_to_heading: bool = True
    rotate_to_heading_min_angle: float = 0.785        # rad
    rotate_to_heading_angular_vel: float = 1.8        # rad/s
    max_angular_accel: float = 3.2                    # rad/s^2

    def row(self) -> list[float]:
        """Its values as the columns ``NP_VEL`` .. ``NP_ROTATE_ACCEL`` of the kind's row."""
        return [self.desired_linear_vel, self.lookahead_dist, self.min_lookahead_dist,
                self.max_lookahead_dist, self.lookahead_time,
                float(self.use_velocity_scaled_lookahead_dist),
                float(self.use_regulated_linear_velocity_scaling),
                self.regulated_linear_scaling_min_radius, self.regulated_linear_scaling_min_speed,
                self.min_approach_linear_velocity, self.approach_velocity_scaling_dist,
                float(self.use_rotate_to_heading), self.rotate_to_heading_min_angle,
                self.rotate_to_heading_angular_vel, self.max_angular_accel]


def _rpp_row(p: RppParams) -> np.ndarray:
    """A kind's row holding only RPP's columns (what the helpers below read)."""
    row = np.zeros(NP_SIZE)
    row[NP_VEL:NP_ROTATE_ACCEL + 1] = p.row()
    return row


@jit
def _lookahead_distance(cp, speed):
    if cp[NP_SCALED_LOOKAHEAD] == 0.0:
        return cp[NP_LOOKAHEAD]
    return min(max(abs(speed) * cp[NP_LOOKAHEAD_TIME], cp[NP_MIN_LOOKAHEAD]), cp[NP_MAX_LOOKAHEAD])


def lookahead_distance(speed: float, p: RppParams) -> float:
    """``getLookAheadDistance``: |v| lookahead_time clamped to [min, max] when velocity-scaled,
    else ``lookahead_dist``."""
    return _lookahead_distance(_rpp_row(p), speed)


@jit
def _circle_segment_intersection(x1, y1, x2, y2, r):
    dx, dy = x2 - x1, y2 - y1
    dr2 = dx * dx + dy * dy
    big_d = x1 * y2 - x2 * y1
    dd = (x2 * x2 + y2 * y2) - (x1 * x1 + y1 * y1)
    root = math.sqrt(max(r * r * dr2 - big_d * big_d, 0.0))
    s = math.copysign(1.0, dd)
    return (big_d * dy + s * dx * root) / dr2, (-big_d * dx + s * dy * root) / dr2


def circle_segment_intersection(p1: np.ndarray, p2: np.ndarray, r: float) -> np.ndarray:
    """``circleSegmentIntersection``: the point of segment p1-p2 (p1 inside, p2 outside the
    circle of radius ``r`` about the origin) on that circle."""
    return np.array(_circle_segment_intersection(p1[0], p1[1], p2[0], p2[1], r))


@jit
def _lookahead_point(local, distance):
    n = local.shape[0]
    for i in range(n):
        if math.hypot(local[i, 0], local[i, 1]) >= distance:
            if i == 0:
                return local[0, 0], local[0, 1]
            return _circle_segment_intersection(local[i - 1, 0], local[i - 1, 1], local[i, 0],
                                                local[i, 1], distance)
    return local[n - 1, 0], local[n - 1, 1]


def lookahead_point(local: np.ndarray, distance: float) -> np.ndarray:
    """``getLookAheadPoint`` (no interpolation after the goal): on the local plan (robot frame,
    (N, 2)), the point at ``distance`` from the robot on the segment that leaves that circle
    first; the first pose if it is outside already; the last pose if none is."""
    return np.array(_lookahead_point(np.asarray(local, dtype=float), distance))


@jit
def curvature(point):
    """``calculateCurvature``: 2 y / (x^2 + y^2) of the point (robot frame), 0 within 0.001 m^2."""
    dist2 = point[0] * point[0] + point[1] * point[1]
    return 2.0 * point[1] / dist2 if dist2 > 0.001 else 0.0


@jit
def curvature_constraint(speed, kappa, min_radius):
    """``heuristics::curvatureConstraint``: the speed scaled by r / min_radius below that radius."""
    radius = abs(1.0 / kappa) if kappa != 0.0 else math.inf
    return speed * (1.0 - abs(radius - min_radius) / min_radius) if radius < min_radius else speed


@jit
def _approach_constraint(speed, local, min_speed, distance):
    n = local.shape[0]
    remaining = 0.0
    for i in range(1, n):
        remaining += math.hypot(local[i, 0] - local[i - 1, 0], local[i, 1] - local[i - 1, 1])
    scale = math.hypot(local[n - 1, 0], local[n - 1, 1]) / distance if remaining < distance else 1.0
    return min(speed, max(speed * scale, min_speed))


def approach_constraint(speed: float, local: np.ndarray, min_speed: float, distance: float) -> float:
    """``heuristics::approachVelocityConstraint``: with less than ``distance`` of local plan left,
    the speed scaled by the robot's distance to the plan's last pose over ``distance``, not below
    ``min_speed`` (and never above ``speed``)."""
    return _approach_constraint(speed, np.asarray(local, dtype=float), min_speed, distance)


@jit
def _regulated_speed(cp, kappa, local):
    v = cp[NP_VEL]
    if cp[NP_REGULATED] != 0.0:
        v = curvature_constraint(v, kappa, cp[NP_MIN_RADIUS])
    v = max(v, cp[NP_MIN_SPEED])
    v = _approach_constraint(v, local, cp[NP_MIN_APPROACH], cp[NP_APPROACH_DIST])
    return min(max(abs(v), 0.0), cp[NP_VEL])


def regulated_speed(kappa: float, local: np.ndarray, p: RppParams) -> float:
    """``applyConstraints`` without a costmap (no cost regulation) and without reversing: the
    curvature-regulated speed, at least ``regulated_linear_scaling_min_speed``, then the approach
    scaling, clamped to [0, desired_linear_vel]."""
    return _regulated_speed(_rpp_row(p), kappa, np.asarray(local, dtype=float))


@jit
def _rpp_rotation(cp, cx, cy, yaw, goal_yaw, at_goal):
    """(whether to rotate in place, the heading error [rad] to rotate through)."""
    if cp[NP_ROTATE] == 0.0:
        return False, 0.0
    if at_goal:
        return True, wrap(goal_yaw - yaw)
    angle = math.atan2(cy, cx)
    return abs(angle) > cp[NP_ROTATE_MIN_ANGLE], angle


def rpp_rotation(carrot: Sequence[float], yaw: float, goal_yaw: float, at_goal: bool,
                 p: RppParams) -> float | None:
    """RPP's ``shouldRotateToGoalHeading`` and ``shouldRotateToPath`` (use_rotate_to_heading): the
    heading error [rad] to rotate through in place -- to the goal heading ``at_goal`` (the carrot
    within the goal checker's xy tolerance), else to the carrot when it is more than
    ``rotate_to_heading_min_angle`` off -- or None (drive on)."""
    rotate, angle = _rpp_rotation(_rpp_row(p), carrot[0], carrot[1], yaw, goal_yaw, at_goal)
    return angle if rotate else None


# --- the route (RPP's path handler) -------------------------------------------------------------
@jit
def _upper(path, begin, search):
    """``first_after_integrated_distance`` from ``begin``: the index after the first pose at
    which the integrated distance exceeds ``search`` (or the end)."""
    n = path.shape[0]
    for k in range(begin, n):
        if path[k, 2] - path[begin, 2] > search:
            return k + 1
    return n


@jit
def _closest(path, begin, x, y, search):
    """The closest pose to (x, y) within ``search`` [m] of path from ``begin`` on (with
    ``transformGlobalPlan``'s rule that at least two poses stay ahead): the new begin."""
    upper = _upper(path, begin, search)
    i, best = begin, math.inf
    for k in range(begin, upper):
        dist = math.hypot(path[k, 0] - x, path[k, 1] - y)
        if dist < best:
            i, best = k, dist
    if upper > begin and path.shape[0] > 1 and i == upper - 1:
        i = max(upper - 2, 0)
    return i


@jit
def _local_plan(path, begin, x, y, yaw, search, extent):
    """``transformGlobalPlan``: (the new begin, the poses from the closest one up to the first
    farther than ``extent`` [m] from the robot, in the robot frame (N, 2))."""
    i = _closest(path, begin, x, y, search)
    n = path.shape[0]
    end = n
    for k in range(i, n):
        if math.hypot(path[k, 0] - x, path[k, 1] - y) > extent:
            end = k
            break
    if end == i:
        end = i + 1
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.empty((end - i, 2))
    for k in range(i, end):
        dx, dy = path[k, 0] - x, path[k, 1] - y
        local[k - i, 0] = c * dx + s * dy
        local[k - i, 1] = -s * dx + c * dy
    return i, local


@jit
def _distance_and_heading(path, begin, x, y, search):
    """Distance [m] of (x, y) from the route's segments near the pruned plan (from the segment
    before ``begin`` to ``search`` beyond it) and the heading [rad] of the closest segment."""
    lo = max(begin - 1, 0)
    hi = min(_upper(path, begin, search), path.shape[0] - 1)
    best, bx, by, sx, sy = math.inf, 0.0, 0.0, 1.0, 0.0
    for j in range(lo, hi):
        ax, ay = path[j, 0], path[j, 1]
        abx, aby = path[j + 1, 0] - ax, path[j + 1, 1] - ay
        length2 = max(abx * abx + aby * aby, 1e-18)
        t = min(max(((x - ax) * abx + (y - ay) * aby) / length2, 0.0), 1.0)
        dx = ax + t * abx - x
        dy = ay + t * aby - y
        d2 = dx * dx + dy * dy
        if d2 < best:
            best, bx, by, sx, sy = d2, dx, dy, abx, aby
    return math.hypot(bx, by), math.atan2(sy, sx)


class Route:
    """The global plan of RPP's path handler: the poses (N, 2) of /reference_path
    (``core.path_table``: with their arc length), pruned as the robot moves on (``begin``)."""

    def __init__(self, points: Sequence[Sequence[float]]):
        self.path = path_table(points)
        if len(self.path) < 2:
            raise ValueError('the path needs at least two poses')
        self.points = self.path[:, :2]
        self.begin = 0

    def closest(self, x: float, y: float, search: float) -> int:
        """The closest pose to (x, y) within ``search`` [m] of path from ``begin`` on; prunes the
        plan to it."""
        self.begin = int(_closest(self.path, self.begin, x, y, search))
        return self.begin

    def local_plan(self, x: float, y: float, yaw: float, search: float, extent: float) -> np.ndarray:
        """``transformGlobalPlan``: the poses from the closest one up to the first farther than
        ``extent`` [m] from the robot, in the robot frame."""
        begin, local = _local_plan(self.path, self.begin, x, y, yaw, search, extent)
        self.begin = int(begin)
        return local

    def distance_and_heading(self, x: float, y: float, search: float) -> tuple[float, float]:
        """Distance [m] of (x, y) from the route near the pruned plan and the heading [rad] of its
        closest segment."""
        return _distance_and_heading(self.path, self.begin, x, y, search)


# --- the Nav2 controller, compiled --------------------------------------------------------------
@jit
def _at_goal(cp, st, path, m):
    """SimpleGoalChecker, stateful: the position within tolerance, then the heading."""
    n = path.shape[0]
    if st[NS_XY] == 0.0:
        if math.hypot(m[M_X] - path[n - 1, 0], m[M_Y] - path[n - 1, 1]) <= cp[NP_XY_TOL]:
            st[NS_XY] = 1.0
    goal_yaw = math.atan2(path[n - 1, 1] - path[n - 2, 1], path[n - 1, 0] - path[n - 2, 0])
    return st[NS_XY] != 0.0 and abs(wrap(goal_yaw - m[M_YAW])) <= cp[NP_YAW_TOL]


@jit
def _compute(cp, st, path, m, dt):
    """A new twist (v_c, omega_c) at a controller tick: the goal checker, the shim, RPP."""
    st[NS_ROTATING] = 0.0
    if st[NS_GOAL] != 0.0 or _at_goal(cp, st, path, m):
        st[NS_GOAL] = 1.0
        return 0.0, 0.0
    begin, local = _local_plan(path, int(st[NS_BEGIN]), m[M_X], m[M_Y], m[M_YAW], cp[NP_SEARCH],
                               cp[NP_EXTENT])
    st[NS_BEGIN] = begin
    # The shim's plan: a new plan from the robot's position along the rest of the route.
    plan = np.empty((local.shape[0] + 1, 2))
    plan[0, 0] = plan[0, 1] = 0.0
    plan[1:] = local
    target = _sampled_index(plan, cp[NP_SHIM_FORWARD])
    angle = math.atan2(plan[target, 1], plan[target, 0])
    if _engaged(st, angle, cp[NP_SHIM_DIST], cp[NP_SHIM_DISENGAGE]):
        st[NS_ROTATING] = 1.0
        return 0.0, _rotate(angle, m[M_OMEGA], cp[NP_SHIM_RATE], cp[NP_SHIM_ACCEL], dt)
    cx, cy = _lookahead_point(local, _lookahead_distance(cp, m[M_V]))
    # stateful (default): reached once, until the next plan (``setPlan`` resets it)
    if math.hypot(cx, cy) < cp[NP_XY_TOL]:
        st[NS_CARROT_AT_GOAL] = 1.0
    n = path.shape[0]
    goal_yaw = math.atan2(path[n - 1, 1] - path[n - 2, 1], path[n - 1, 0] - path[n - 2, 0])
    rotate, heading = _rpp_rotation(cp, cx, cy, m[M_YAW], goal_yaw, st[NS_CARROT_AT_GOAL] != 0.0)
    if rotate:
        st[NS_ROTATING] = 1.0
        return 0.0, _rotate(heading, m[M_OMEGA], cp[NP_ROTATE_RATE], cp[NP_ROTATE_ACCEL], dt)
    kappa = curvature((cx, cy))
    v = _regulated_speed(cp, kappa, local)
    return v, v * kappa


@jit
def twist(cp, st, path, stamp, m):
    """The held twist (v_c, omega_c) of the step at ``stamp`` [s]: computed anew at the first step
    of each controller period (the same whichever of the torques and V asks first), a new plan
    at the first of each plan period."""
    ns = round(stamp * 1e9)
    tick = ns // int(cp[NP_TICK_NS])
    if tick != st[NS_TICK]:
        st[NS_TICK] = tick
        plan = ns // int(cp[NP_PLAN_NS])
        if plan != st[NS_PLAN]:
            st[NS_PLAN] = plan
            st[NS_PATH_UPDATED] = 1.0   # the shim's setPlan
            st[NS_CARROT_AT_GOAL] = 0.0
        st[NS_VC], st[NS_WC] = _compute(cp, st, path, m, cp[NP_TICK_NS] * 1e-9)
    return st[NS_VC], st[NS_WC]


@jit
def nav2_peer_control(cp, o, st, path, stamp, m, ref, active):
    """The kind's compiled step (``wmr_controllers.interface``, a step with a state): V (module
    docstring), and when ``active`` the inner loop's torques towards the held twist (else zeros).
    ``ref`` is not read: the peer follows the path."""
    v_c, omega_c = twist(cp, st, path, stamp, m)
    e_d, heading = _distance_and_heading(path, int(st[NS_BEGIN]), m[M_X], m[M_Y], cp[NP_SEARCH])
    loop, tau_r, tau_l = velocity_loop(cp, o, m[M_V], m[M_OMEGA], v_c, omega_c, cp[NP_TV],
                                       cp[NP_TW], active)
    return 0.5 * e_d * e_d + 1.0 - math.cos(wrap(heading - m[M_YAW])) + loop, tau_r, tau_l


# --- the controller kind ------------------------------------------------------------------------
_DOC = 'https://docs.nav2.org/configuration/packages/'
NAV2_PEER_SCHEMA = (
    Param('controller_frequency', DOUBLE, 20.0, 'rate of the Nav2 controller (controller server '
          'controller_frequency); the twist is held in between', 'Hz', low=0.0, low_open=True),
    Param('plan_update_frequency', DOUBLE, 1.0, 'rate at which a new plan (the route from the '
          'robot on) reaches the shim (the default behaviour tree replans at 1 Hz)', 'Hz',
          low=0.0, low_open=True),
    Param('xy_goal_tolerance', DOUBLE, 0.25, 'goal checker: P_o this close to the goal ends the '
          'motion (SimpleGoalChecker xy_goal_tolerance)', 'm', low=0.0, low_open=True),
    Param('yaw_goal_tolerance', DOUBLE, 0.25, 'goal checker: heading tolerance at the goal '
          '(SimpleGoalChecker yaw_goal_tolerance)', 'rad', low=0.0, low_open=True),
    Param('shim.angular_dist_threshold', DOUBLE, 0.785, 'heading error to the path above which '
          'the shim rotates in place', 'rad', low=0.0, low_open=True),
    Param('shim.angular_disengage_threshold', DOUBLE, 0.3925, 'heading error below which a '
          'rotation hands back to RPP', 'rad', low=0.0, low_open=True),
    Param('shim.forward_sampling_distance', DOUBLE, 0.5, 'distance along the plan of the point '
          'whose heading the shim checks', 'm', low=0.0, low_open=True),
    Param('shim.rotate_to_heading_angular_vel', DOUBLE, 1.8, 'rotation speed in place', 'rad/s',
          low=0.0, low_open=True),
    Param('rpp.lookahead_dist', DOUBLE, 0.6, 'fixed lookahead (without velocity scaling)', 'm',
          low=0.0, low_open=True),
    Param('rpp.min_lookahead_dist', DOUBLE, 0.3, 'smallest velocity-scaled lookahead', 'm',
          low=0.0, low_open=True),
    Param('rpp.max_lookahead_dist', DOUBLE, 0.9, 'largest velocity-scaled lookahead', 'm',
          low=0.0, low_open=True),
    Param('rpp.lookahead_time', DOUBLE, 1.5, 'lookahead = |v| lookahead_time (velocity scaled)',
          's', low=0.0, low_open=True),
    Param('rpp.use_velocity_scaled_lookahead_dist', BOOL, False, 'velocity-scaled lookahead'),
    Param('rpp.use_regulated_linear_velocity_scaling', BOOL, True, 'curvature regulation of the '
          'speed'),
    Param('rpp.regulated_linear_scaling_min_radius', DOUBLE, 0.9, 'radius below which the speed '
          'is scaled down', 'm', low=0.0, low_open=True),
    Param('rpp.regulated_linear_scaling_min_speed', DOUBLE, 0.25, 'least regulated speed', 'm/s',
          low=0.0),
    Param('rpp.min_approach_linear_velocity', DOUBLE, 0.05, 'least speed on approach to the goal',
          'm/s', low=0.0, low_open=True),
    Param('rpp.approach_velocity_scaling_dist', DOUBLE, 0.6, 'path left at which the approach '
          'slows down', 'm', low=0.0, low_open=True),
    Param('rpp.use_rotate_to_heading', BOOL, True, 'RPP\'s own rotation in place: towards the '
          'carrot beyond rotate_to_heading_min_angle, and to the goal heading at the goal'),
    Param('rpp.rotate_to_heading_min_angle', DOUBLE, 0.785, 'angle to the carrot above which RPP '
          'rotates in place', 'rad', low=0.0, low_open=True),
    Param('rpp.rotate_to_heading_angular_vel', DOUBLE, 1.8, 'RPP\'s rotation speed in place',
          'rad/s', low=0.0, low_open=True),
    Param('rpp.max_robot_pose_search_dist', DOUBLE, 1.5, 'path searched for the closest pose '
          '(default: half the local costmap)', 'm', low=0.0, low_open=True),
    Param('rpp.local_plan_extent', DOUBLE, 1.5, 'poses farther from the robot are left out of '
          'the local plan (half the local costmap)', 'm', low=0.0, low_open=True),
    *VELOCITY_LOOP_SCHEMA,
)


class Nav2PeerController(Controller):
    """Rotation Shim around Regulated Pure Pursuit, through a first-order inner loop on (v, omega).

    ``set_path(points)`` gives it the route (the poses of /reference_path) before the first step
    (``needs_path``); ``torques(m, ref)`` ignores ``ref`` (the peer follows the geometry). Its
    step is the compiled :func:`nav2_peer_control` on its row ``params`` and its state row
    ``state`` (``NS_*``), which the batch runner's kernel runs too.
    """

    kind = 'nav2_peer'
    SCHEMA = NAV2_PEER_SCHEMA
    needs_path = True
    compiled = staticmethod(nav2_peer_control)
    compiled_state = staticmethod(initial_state)

    def __init__(self, robot: RobotParams, limits: Limits, period: float, shim: ShimParams,
                 rpp: RppParams, *, controller_frequency: float = 20.0,
                 plan_update_frequency: float = 1.0, xy_goal_tolerance: float = 0.25,
                 yaw_goal_tolerance: float = 0.25, max_robot_pose_search_dist: float = 1.5,
                 local_plan_extent: float = 1.5, time_constant: Sequence[float] = (0.05, 0.05),
                 compensation: bool = True, observer_gain: float = 1.0,
                 observer_bandwidth: float = 0.0):
        self.robot, self.limits, self.period = robot, limits, period
        self.shim_params, self.rpp = shim, rpp
        self.tick_ns = round(1e9 / controller_frequency)
        self.plan_ns = round(1e9 / plan_update_frequency)
        self.loop = VelocityLoop(robot, limits, period, time_constant, compensation, observer_gain,
                                 observer_bandwidth)
        self.time_constant, self.compensation = self.loop.time_constant, compensation
        self.observer = self.loop.observer
        self.params = np.concatenate([self.loop.params, np.zeros(NP_SIZE - CP_SIZE)])
        self.params[NP_TV:NP_SHIM_ACCEL + 1] = (
            *self.time_constant, self.tick_ns, self.plan_ns, xy_goal_tolerance,
            yaw_goal_tolerance, max_robot_pose_search_dist, local_plan_extent,
            shim.angular_dist_threshold, shim.angular_disengage_threshold,
            shim.forward_sampling_distance, shim.rotate_to_heading_angular_vel,
            shim.max_angular_accel)
        self.params[NP_VEL:] = rpp.row()
        self.state = initial_state()
        self.path: np.ndarray | None = None

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'Nav2PeerController':
        """The peer from the validated values of ``SCHEMA`` and the shared ones; ConfigError when
        the lookahead bounds are crossed or the disengage threshold exceeds the engage one."""
        if values['rpp.min_lookahead_dist'] > values['rpp.max_lookahead_dist']:
            raise ConfigError('rpp.min_lookahead_dist', 'must not exceed rpp.max_lookahead_dist')
        if values['shim.angular_disengage_threshold'] > values['shim.angular_dist_threshold']:
            raise ConfigError('shim.angular_disengage_threshold',
                              'must not exceed shim.angular_dist_threshold (the hysteresis)')
        limits = Limits.from_values(values)
        shim = ShimParams(values['shim.angular_dist_threshold'],
                          values['shim.angular_disengage_threshold'],
                          values['shim.forward_sampling_distance'],
                          values['shim.rotate_to_heading_angular_vel'], limits.max_angular_accel)
        rpp = RppParams(limits.max_speed, values['rpp.lookahead_dist'],
                        values['rpp.min_lookahead_dist'], values['rpp.max_lookahead_dist'],
                        values['rpp.lookahead_time'], values['rpp.use_velocity_scaled_lookahead_dist'],
                        values['rpp.use_regulated_linear_velocity_scaling'],
                        values['rpp.regulated_linear_scaling_min_radius'],
                        values['rpp.regulated_linear_scaling_min_speed'],
                        values['rpp.min_approach_linear_velocity'],
                        values['rpp.approach_velocity_scaling_dist'],
                        values['rpp.use_rotate_to_heading'], values['rpp.rotate_to_heading_min_angle'],
                        values['rpp.rotate_to_heading_angular_vel'], limits.max_angular_accel)
        return cls(RobotParams.from_values(values), limits, values['control_period'], shim, rpp,
                   controller_frequency=values['controller_frequency'],
                   plan_update_frequency=values['plan_update_frequency'],
                   xy_goal_tolerance=values['xy_goal_tolerance'],
                   yaw_goal_tolerance=values['yaw_goal_tolerance'],
                   max_robot_pose_search_dist=values['rpp.max_robot_pose_search_dist'],
                   local_plan_extent=values['rpp.local_plan_extent'],
                   time_constant=values['inner_loop.time_constant'],
                   compensation=values['disturbance_compensation'],
                   observer_gain=values['disturbance_gain'],
                   observer_bandwidth=values['disturbance_bandwidth'])

    # --- the interface of a controller kind (wmr_controllers.interface.Controller) -----------
    @property
    def needs_wheel_states(self) -> bool:  # type: ignore[override]  # the interface's default is a class attribute
        return self.compensation

    def describe(self) -> str:
        return (f'Rotation Shim + Regulated Pure Pursuit at {1e9 / self.tick_ns:g} Hz, '
                f'{self.loop.describe()}')

    def set_path(self, points: Sequence[Sequence[float]]) -> None:
        """The route: the poses (x, y) of /reference_path, start to goal (the route's pruning
        starts anew)."""
        path = path_table(points)
        if len(path) < 2:
            raise ValueError('the path needs at least two poses')
        self.path = path
        self.state[NS_BEGIN] = 0.0

    def observe(self, stamp: float, omega_r: float, omega_l: float, applied: tuple[float, float]) -> None:
        self.loop.observe(stamp, omega_r, omega_l, applied)

    def _route(self) -> np.ndarray:
        if self.path is None:
            raise RuntimeError('nav2_peer: no path (set_path) before the first step')
        return self.path

    def _step(self, m: Measurement, active: bool) -> tuple[float, float, float]:
        return nav2_peer_control(self.params, self.observer.state, self.state, self._route(),
                                 float(m.stamp), core.measurement(m), (0.0,) * 9, active)

    def torques(self, m: Measurement, ref: Reference | None = None) -> tuple[float, float]:
        """(tau_r, tau_l) [N m]: the inner loop towards the held twist, under the limits."""
        _, tau_r, tau_l = self._step(m, True)
        return tau_r, tau_l

    def lyapunov(self, m: Measurement, ref: Reference | None = None) -> float:
        """V (module docstring)."""
        return self._step(m, False)[0]

    def inner_loop(self, m: Measurement, v_c: float, omega_c: float) -> tuple[float, float]:
        """(tau_r, tau_l) [N m] asking v' = (v_c - v) / T_v and omega' = (omega_c - omega) / T_omega,
        under the limits, through the nominal model (``wmr_controllers.controllers.VelocityLoop``)."""
        return self.loop.torques(m, v_c, omega_c)

    # --- the Nav2 controller -------------------------------------------------------------------
    def twist(self, m: Measurement) -> tuple[float, float]:
        """The held twist (v_c, omega_c) of this step (:func:`twist`)."""
        return twist(self.params, self.state, self._route(), float(m.stamp), core.measurement(m))

    @property
    def rotating(self) -> bool:
        """Whether the held twist is a rotation in place (the shim's or RPP's)."""
        return bool(self.state[NS_ROTATING])

    @property
    def goal_reached(self) -> bool:
        return bool(self.state[NS_GOAL])
