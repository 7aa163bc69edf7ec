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

Parameters with one home elsewhere: the maximum speed (RPP ``desired_linear_vel``) is
``limits.max_speed`` and the shim's ``max_angular_accel`` is ``limits.max_angular_accel``
(config/robot.yaml). docs/results.md, "The Nav2 peer", lists every value with its Nav2 default.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from wmr_common.conventions import Measurement, Reference, wrap_angle
from wmr_common.params import BOOL, DOUBLE, ConfigError, Param
from wmr_common.shared import Limits, RobotParams
from wmr_controllers.controllers import VELOCITY_LOOP_SCHEMA, VelocityLoop
from wmr_controllers.interface import Controller


# --- Rotation Shim ------------------------------------------------------------------------------
@dataclass(frozen=True)
class ShimParams:
    angular_dist_threshold: float = 0.785        # rad
    angular_disengage_threshold: float = 0.3925  # rad
    forward_sampling_distance: float = 0.5       # m
    rotate_to_heading_angular_vel: float = 1.8   # rad/s
    max_angular_accel: float = 3.2               # rad/s^2


def sampled_point(plan: np.ndarray, distance: float) -> np.ndarray:
    """``getSampledPathPt``: the first pose of ``plan`` (N, 2) after the first that is at least
    ``distance`` from the first (Euclidean), else the last pose."""
    if len(plan) < 2:
        raise ValueError('a plan of fewer than two poses has no sampled point')
    far = np.flatnonzero(np.hypot(*(plan[1:] - plan[0]).T) >= distance)
    return plan[1 + far[0]] if far.size else plan[-1]


def rotate_to_heading(angle: float, omega: float, p: ShimParams, dt: float) -> float:
    """``computeRotateToHeadingCommand`` (closed loop): the rotation speed [rad/s] towards a
    heading ``angle`` [rad] away, given the measured ``omega`` [rad/s] and the control period
    ``dt`` [s]: ``rotate_to_heading_angular_vel`` towards the heading, within
    ``max_angular_accel * dt`` of ``omega``, and at most sqrt(2 max_angular_accel |angle|)."""
    sign = 1.0 if angle > 0.0 else -1.0
    a = p.max_angular_accel
    w = min(max(sign * p.rotate_to_heading_angular_vel, omega - a * dt), omega + a * dt)
    stop = math.sqrt(2.0 * a * abs(angle))
    return sign * stop if abs(w) > stop else w


class RotationShim:
    """The shim's state: ``path_updated`` (a new plan not yet handed on to RPP) and
    ``in_rotation`` (it is rotating: the disengage threshold applies)."""

    def __init__(self, p: ShimParams):
        self.p = p
        self.path_updated = False
        self.in_rotation = False

    def new_plan(self) -> None:
        """``setPlan`` (rotate_to_heading_once false): every new plan is checked."""
        self.path_updated = True

    def engaged(self, angle: float) -> bool:
        """Whether the shim rotates this cycle, given the heading error ``angle`` [rad] to the
        sampled point of the plan; keeps the hysteresis of ``computeVelocityCommands``."""
        if self.path_updated:
            threshold = (self.p.angular_disengage_threshold if self.in_rotation
                         else self.p.angular_dist_threshold)
            if abs(angle) > threshold:
                self.in_rotation = True
                return True
            self.path_updated = False
        self.in_rotation = False
        return False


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


def lookahead_distance(speed: float, p: RppParams) -> float:
    """``getLookAheadDistance``: |v| lookahead_time clamped to [min, max] when velocity-scaled,
    else ``lookahead_dist``."""
    if not p.use_velocity_scaled_lookahead_dist:
        return p.lookahead_dist
    return min(max(abs(speed) * p.lookahead_time, p.min_lookahead_dist), p.max_lookahead_dist)


def circle_segment_intersection(p1: np.ndarray, p2: np.ndarray, r: float) -> np.ndarray:
    """``circleSegmentIntersection``: the point of segment p1-p2 (p1 inside, p2 outside the
    circle of radius ``r`` about the origin) on that circle."""
    (x1, y1), (x2, y2) = p1, p2
    dx, dy = x2 - x1, y2 - y1
    dr2 = dx * dx + dy * dy
    big_d = x1 * y2 - x2 * y1
    dd = (x2 * x2 + y2 * y2) - (x1 * x1 + y1 * y1)
    root = math.sqrt(max(r * r * dr2 - big_d * big_d, 0.0))
    s = math.copysign(1.0, dd)
    return np.array([(big_d * dy + s * dx * root) / dr2, (-big_d * dx + s * dy * root) / dr2])


def lookahead_point(local: np.ndarray, distance: float) -> np.ndarray:
    """``getLookAheadPoint`` (no interpolation after the goal): on the local plan (robot frame,
    (N, 2)), the point at ``distance`` from the robot on the segment that leaves that circle
    first; the first pose if it is outside already; the last pose if none is."""
    far = np.flatnonzero(np.hypot(local[:, 0], local[:, 1]) >= distance)
    if not far.size:
        return local[-1]
    i = int(far[0])
    if i == 0:
        return local[0]
    return circle_segment_intersection(local[i - 1], local[i], distance)


def curvature(point: Sequence[float] | np.ndarray) -> float:
    """``calculateCurvature``: 2 y / (x^2 + y^2) of the point (robot frame), 0 within 0.001 m^2."""
    dist2 = point[0] * point[0] + point[1] * point[1]
    return 2.0 * point[1] / dist2 if dist2 > 0.001 else 0.0


def curvature_constraint(speed: float, kappa: float, min_radius: float) -> float:
    """``heuristics::curvatureConstraint``: the speed scaled by r / min_radius below that radius."""
    radius = abs(1.0 / kappa) if kappa != 0.0 else math.inf
    return speed * (1.0 - abs(radius - min_radius) / min_radius) if radius < min_radius else speed


def approach_constraint(speed: float, local: np.ndarray, min_speed: float, distance: float) -> float:
    """``heuristics::approachVelocityConstraint``: with less than ``distance`` of local plan left,
    the speed scaled by the robot's distance to the plan's last pose over ``distance``, not below
    ``min_speed`` (and never above ``speed``)."""
    remaining = float(np.sum(np.hypot(*np.diff(local, axis=0).T))) if len(local) > 1 else 0.0
    scale = math.hypot(*local[-1]) / distance if remaining < distance else 1.0
    return min(speed, max(speed * scale, min_speed))


def regulated_speed(kappa: float, local: np.ndarray, p: RppParams) -> float:
    """``applyConstraints`` without a costmap (no cost regulation) and without reversing: the
    curvature-regulated speed, at least ``regulated_linear_scaling_min_speed``, then the approach
    scaling, clamped to [0, desired_linear_vel]."""
    v = p.desired_linear_vel
    if p.use_regulated_linear_velocity_scaling:
        v = curvature_constraint(v, kappa, p.regulated_linear_scaling_min_radius)
    v = max(v, p.regulated_linear_scaling_min_speed)
    v = approach_constraint(v, local, p.min_approach_linear_velocity, p.approach_velocity_scaling_dist)
    return min(max(abs(v), 0.0), p.desired_linear_vel)


def rpp_rotation(carrot: np.ndarray, yaw: float, goal_yaw: float, at_goal: bool,
                 p: RppParams) -> float | None:
    """RPP's ``shouldRotateToGoalHeading`` and ``shouldRotateToPath`` (use_rotate_to_heading): the
    heading error [rad] to rotate through in place -- to the goal heading ``at_goal`` (the carrot
    within the goal checker's xy tolerance), else to the carrot when it is more than
    ``rotate_to_heading_min_angle`` off -- or None (drive on)."""
    if not p.use_rotate_to_heading:
        return None
    if at_goal:
        return wrap_angle(goal_yaw - yaw)
    angle = math.atan2(carrot[1], carrot[0])
    return angle if abs(angle) > p.rotate_to_heading_min_angle else None


def to_robot_frame(points: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    """Points (N, 2) of the odom frame in the frame of a robot at (x, y, yaw)."""
    c, s = math.cos(yaw), math.sin(yaw)
    d = points - np.array([x, y])
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


class Route:
    """The global plan of RPP's path handler: the poses (N, 2) of /reference_path, pruned as the
    robot moves on (``begin``)."""

    def __init__(self, points: Sequence[Sequence[float]]):
        self.points = np.asarray(points, dtype=float).reshape(-1, 2)
        if len(self.points) < 2:
            raise ValueError('the path needs at least two poses')
        steps = np.hypot(*np.diff(self.points, axis=0).T)
        self.s = np.concatenate([[0.0], np.cumsum(steps)])
        self.begin = 0

    def _upper(self, search: float) -> int:
        """``first_after_integrated_distance`` from ``begin``: the index after the first pose
        at which the integrated distance exceeds ``search`` (or the end)."""
        over = np.flatnonzero(self.s[self.begin:] - self.s[self.begin] > search)
        return self.begin + int(over[0]) + 1 if over.size else len(self.points)

    def closest(self, x: float, y: float, search: float) -> int:
        """The closest pose to (x, y) within ``search`` [m] of path from ``begin`` on (with
        ``transformGlobalPlan``'s rule that at least two poses stay ahead); prunes the plan to it."""
        upper = self._upper(search)
        window = self.points[self.begin:upper]
        i = self.begin + int(np.argmin(np.hypot(window[:, 0] - x, window[:, 1] - y)))
        if upper > self.begin and len(self.points) > 1 and i == upper - 1:
            i = max(upper - 2, 0)
        self.begin = i
        return i

    def local_plan(self, x: float, y: float, yaw: float, search: float, extent: float) -> np.ndarray:
        """``transformGlobalPlan``: the poses from the closest one up to the first farther than
        ``extent`` [m] from the robot, in the robot frame."""
        i = self.closest(x, y, search)
        ahead = self.points[i:]
        far = np.flatnonzero(np.hypot(ahead[:, 0] - x, ahead[:, 1] - y) > extent)
        ahead = ahead[:far[0]] if far.size else ahead
        if not len(ahead):
            ahead = self.points[i:i + 1]
        return to_robot_frame(ahead, x, y, yaw)

    def distance_and_heading(self, x: float, y: float, search: float) -> tuple[float, float]:
        """Distance [m] of (x, y) from the route's segments near the pruned plan (from the segment
        before ``begin`` to ``search`` beyond it) and the heading [rad] of the closest segment."""
        lo = max(self.begin - 1, 0)
        hi = min(self._upper(search), len(self.points) - 1)
        a = self.points[lo:hi]
        b = self.points[lo + 1:hi + 1]
        ab = b - a
        length2 = np.maximum(np.einsum('ij,ij->i', ab, ab), 1e-18)
        t = np.clip(((x - a[:, 0]) * ab[:, 0] + (y - a[:, 1]) * ab[:, 1]) / length2, 0.0, 1.0)
        dx = a[:, 0] + t * ab[:, 0] - x
        dy = a[:, 1] + t * ab[:, 1] - y
        j = int(np.argmin(dx * dx + dy * dy))
        return math.hypot(dx[j], dy[j]), math.atan2(ab[j, 1], ab[j, 0])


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
    (``needs_path``); ``torques(m, ref)`` ignores ``ref`` (the peer follows the geometry).
    """

    kind = 'nav2_peer'
    SCHEMA = NAV2_PEER_SCHEMA
    needs_path = True

    def __init__(self, robot: RobotParams, limits: Limits, period: float, shim: ShimParams,
                 rpp: RppParams, *, controller_frequency: float = 20.0,
                 plan_update_frequency: float = 1.0, xy_goal_tolerance: float = 0.25,
                 yaw_goal_tolerance: float = 0.25, max_robot_pose_search_dist: float = 1.5,
                 local_plan_extent: float = 1.5, time_constant: Sequence[float] = (0.05, 0.05),
                 compensation: bool = True, observer_gain: float = 1.0,
                 observer_bandwidth: float = 0.0):
        self.robot, self.limits, self.period = robot, limits, period
        self.shim_params, self.rpp = shim, rpp
        self.shim = RotationShim(shim)
        # RPP's rotateToHeading is the shim's rotation law with RPP's own speed and acceleration
        self._rpp_rotation = ShimParams(rotate_to_heading_angular_vel=rpp.rotate_to_heading_angular_vel,
                                        max_angular_accel=rpp.max_angular_accel)
        self.tick_ns = round(1e9 / controller_frequency)
        self.plan_ns = round(1e9 / plan_update_frequency)
        self.dt = self.tick_ns * 1e-9
        self.xy_goal_tolerance, self.yaw_goal_tolerance = xy_goal_tolerance, yaw_goal_tolerance
        self.search, self.extent = max_robot_pose_search_dist, local_plan_extent
        self.loop = VelocityLoop(robot, limits, period, time_constant, compensation, observer_gain,
                                 observer_bandwidth)
        self.time_constant, self.compensation = self.loop.time_constant, compensation
        self.observer = self.loop.observer
        self.route: Route | None = None
        self.command = (0.0, 0.0)   # the held twist (v_c, omega_c)
        self.goal_reached = False
        self._xy_reached = False
        self._carrot_at_goal = False
        self.rotating = False       # the current twist is a rotation in place (shim or RPP)
        self._tick: int | None = None
        self._plan: int | None = None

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
        """The route: the poses (x, y) of /reference_path, start to goal."""
        self.route = Route(points)
        pts = self.route.points
        self.goal = pts[-1]
        self.goal_yaw = math.atan2(pts[-1, 1] - pts[-2, 1], pts[-1, 0] - pts[-2, 0])

    def observe(self, stamp: float, omega_r: float, omega_l: float, applied: tuple[float, float]) -> None:
        self.loop.observe(stamp, omega_r, omega_l, applied)

    def torques(self, m: Measurement, ref: Reference | None = None) -> tuple[float, float]:
        """(tau_r, tau_l) [N m]: the inner loop towards the held twist, under the limits."""
        return self.inner_loop(m, *self.twist(m))

    def inner_loop(self, m: Measurement, v_c: float, omega_c: float) -> tuple[float, float]:
        """(tau_r, tau_l) [N m] asking v' = (v_c - v) / T_v and omega' = (omega_c - omega) / T_omega,
        under the limits, through the nominal model (``wmr_controllers.controllers.VelocityLoop``)."""
        return self.loop.torques(m, v_c, omega_c)

    def lyapunov(self, m: Measurement, ref: Reference | None = None) -> float:
        """V (module docstring)."""
        v_c, w_c = self.twist(m)
        assert self.route is not None  # twist() has checked it
        e_d, heading = self.route.distance_and_heading(m.x, m.y, self.search)
        return (0.5 * e_d * e_d + 1.0 - math.cos(wrap_angle(heading - m.yaw))
                + self.loop.lyapunov(m, v_c, w_c))

    # --- the Nav2 controller -------------------------------------------------------------------
    def twist(self, m: Measurement) -> tuple[float, float]:
        """The held twist (v_c, omega_c) of this step: computed anew at the first step of each
        controller period (the same whichever of ``torques`` and ``lyapunov`` asks first)."""
        if self.route is None:
            raise RuntimeError('nav2_peer: no path (set_path) before the first step')
        ns = round(m.stamp * 1e9)
        tick = ns // self.tick_ns
        if tick != self._tick:
            self._tick = tick
            plan = ns // self.plan_ns
            if plan != self._plan:
                self._plan = plan
                self.shim.new_plan()
                self._carrot_at_goal = False
            self.command = self._compute(m)
        return self.command

    def _compute(self, m: Measurement) -> tuple[float, float]:
        self.rotating = False
        if self.goal_reached or self._at_goal(m):
            self.goal_reached = True
            return 0.0, 0.0
        assert self.route is not None  # twist() has checked it
        local = self.route.local_plan(m.x, m.y, m.yaw, self.search, self.extent)
        # The shim's plan: a new plan from the robot's position along the rest of the route.
        plan = np.vstack([[0.0, 0.0], local])
        target = sampled_point(plan, self.shim_params.forward_sampling_distance)
        angle = math.atan2(target[1], target[0])
        if self.shim.engaged(angle):
            self.rotating = True
            return 0.0, rotate_to_heading(angle, m.omega, self.shim_params, self.dt)
        carrot = lookahead_point(local, lookahead_distance(m.v, self.rpp))
        # stateful (default): reached once, until the next plan (``setPlan`` resets it)
        self._carrot_at_goal = (self._carrot_at_goal
                                or math.hypot(carrot[0], carrot[1]) < self.xy_goal_tolerance)
        rotation = rpp_rotation(carrot, m.yaw, self.goal_yaw, self._carrot_at_goal, self.rpp)
        if rotation is not None:
            self.rotating = True
            return 0.0, rotate_to_heading(rotation, m.omega, self._rpp_rotation, self.dt)
        kappa = curvature(carrot)
        v = regulated_speed(kappa, local, self.rpp)
        return v, v * kappa

    def _at_goal(self, m: Measurement) -> bool:
        """SimpleGoalChecker, stateful: the position within tolerance, then the heading."""
        if not self._xy_reached:
            self._xy_reached = math.hypot(m.x - self.goal[0], m.y - self.goal[1]) <= self.xy_goal_tolerance
        return self._xy_reached and abs(wrap_angle(self.goal_yaw - m.yaw)) <= self.yaw_goal_tolerance
