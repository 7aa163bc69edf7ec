"""The trajectory generator node: the reference of each step, the whole path once, and the events
of the reference (docs/architecture.md).

* ``/reference_path`` (latched), published once at start: a pose every 0.05 m and at every corner;
  each pose's ``header.stamp`` is the progress at which the reference passes it (the path length
  up to the pose over the whole length, times the duration; a corner's own progress at a corner),
  its orientation the reference heading there; the last pose is the goal stamped with the
  trajectory's duration.
* ``/reference`` (step QoS), once per step: for step k + 1 on the ``supervisor/state`` of step k
  (which settles the hold of step k + 1), or on the ``clock`` of step k + 1 if that comes first
  (real time, where the supervisor may lag); the progress advances by the elapsed simulation time
  unless the reference is held (kept in integer nanoseconds, so it is exact); the
  point is ``reference_at(trajectory, t_k, progress, held)`` (while held: the pose at the progress
  with zero velocity and acceleration) written with ``reference_fields``, and ``time_from_start``
  is the progress.
* ``/reference_events`` (latched): ``corner`` when the progress passes a corner, ``hold`` and
  ``release`` when ``~/hold`` changes the state, ``end`` once the progress reaches the duration
  (with the path's exact length: ``/reference_path`` samples a curve every 0.05 m).
* ``~/hold`` (std_srvs/SetBool): true holds the progress, false releases it; idempotent, always
  successful, the answer's message says the state.
* parameter ``corner_rate`` (set at run time with ``~/set_parameters``; the supervisor's rate
  resets): 0 runs the reference at its full rate with the path's own heading; r in (0, 1] ramps
  the progress rate to r (by ``rate_change`` per second) and turns the reference's heading ahead
  of each corner (``reference_at``, ``wmr_common.protocol.ReferenceProgress``), from the next
  advance on, like a hold; a ``rate`` event says so on ``/reference_events``.
"""
from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import SetBool
from trajectory_msgs.msg import MultiDOFJointTrajectory

from wmr_common.codec import (encode_events, event_status, leading_stamp_ns, reference_bytes,
                              set_stamp)
from wmr_common.conventions import ODOM_FRAME, yaw_to_quaternion
from wmr_common.node_support import (LATCHED_QOS, declare_schema, node_usage, run_node,
                                     step_publisher, step_subscription)
from wmr_common.protocol import ReferenceProgress
from wmr_common.shared import SHARED

from .trajectories import PATH_SPACING, TRAJECTORY_SCHEMA, make_trajectory, reference_at


def progress_along(points) -> list[float]:
    """For the vertices of a polyline (N, 2): the fraction of its length from the start to each
    vertex, 0 at the first and exactly 1 at the last."""
    cumulative = [0.0]
    for (x0, y0), (x1, y1) in zip(points[:-1], points[1:]):
        cumulative.append(cumulative[-1] + ((x1 - x0) ** 2 + (y1 - y0) ** 2) ** 0.5)
    total = cumulative[-1]
    fractions = [c / total for c in cumulative] if total > 0.0 else [0.0] * len(cumulative)
    fractions[-1] = 1.0
    return fractions


class TrajectoryGeneratorNode(Node):
    """The ``trajectory_generator`` node. ``progress`` (a
    :class:`~wmr_common.protocol.ReferenceProgress`) holds the reference progress of the last
    published reference and whether it is held."""

    def __init__(self, **kwargs):
        super().__init__('trajectory_generator', **kwargs)
        values = declare_schema(self, TRAJECTORY_SCHEMA + SHARED)
        self.trajectory = make_trajectory(values)
        self._corners = self.trajectory.corners()
        self._next_corner = 0           # index into _corners of the next corner to announce
        self._ended = False
        self.progress = ReferenceProgress(rate_change=values['rate_change'])
        self._alpha = values['limits.max_angular_accel']
        self._step_ns = None            # stamp of the newest reference published [ns]
        self.published = 0              # /reference messages

        self._reference_pub = step_publisher(self, MultiDOFJointTrajectory, 'reference')
        self._path_pub = self.create_publisher(Path, 'reference_path', LATCHED_QOS)
        self._events_pub = self.create_publisher(DiagnosticArray, 'reference_events', LATCHED_QOS)
        step_subscription(self, ClockMsg, 'clock', self._on_clock)
        # The state of step k has settled the hold of step k + 1 (the supervisor calls ~/hold
        # before it publishes that state), so the reference of k + 1 goes out on it, while the
        # plant integrates step k: off the critical path of the step (docs/architecture.md).
        self._period_ns = round(values['control_period'] * 1e9)
        step_subscription(self, DiagnosticArray, 'supervisor/state', self._on_supervisor_state)
        self.create_service(SetBool, '~/hold', self._on_hold)
        self.declare_parameter('corner_rate', 0.0, ParameterDescriptor(
            name='corner_rate', description='set at run time by the rate resets: 0 = full rate, '
            'the path\'s own heading; r in (0, 1] = the progress rate ramps to r and the heading '
            'turns ahead of each corner', floating_point_range=[FloatingPointRange(
                from_value=0.0, to_value=1.0)]))
        self.add_on_set_parameters_callback(self._on_set_parameters)


        self._path_pub.publish(self._path_message())
        traj = self.trajectory
        self.get_logger().info(
            f'{traj.name}: {traj.length:g} m in {traj.duration:g} s, {len(self._corners)} corners, '
            f'goal ({traj.goal[0]:g}, {traj.goal[1]:g})')

    # --- /reference_path ------------------------------------------------------------------------
    def _path_message(self) -> Path:
        traj = self.trajectory
        points = traj.path(PATH_SPACING)
        fractions = progress_along(points)
        at_corner = {(c.x, c.y): c.progress for c in self._corners}
        path = Path()
        path.header.frame_id = ODOM_FRAME
        poses = []
        last = len(points) - 1
        for i, ((x, y), fraction) in enumerate(zip(points, fractions)):
            progress = traj.duration if i == last else at_corner.get((x, y), fraction * traj.duration)
            pose = PoseStamped()
            pose.header.frame_id = ODOM_FRAME
            set_stamp(pose.header.stamp, round(progress * 1e9))
            if i == last:
                x, y = traj.goal
            pose.pose.position.x, pose.pose.position.y = float(x), float(y)
            q = pose.pose.orientation
            q.x, q.y, q.z, q.w = yaw_to_quaternion(traj.sample(progress).yaw)
            poses.append(pose)
        path.poses = poses
        return path

    # --- /reference -----------------------------------------------------------------------------
    def _on_clock(self, data: bytes):
        self._publish_reference(leading_stamp_ns(data))

    def _on_supervisor_state(self, data: bytes):
        self._publish_reference(leading_stamp_ns(data) + self._period_ns)

    def _publish_reference(self, t_ns: int):
        """The reference of step ``t_ns``, once: on the state of the step before or on the clock
        of this step, whichever comes first (in real time the supervisor may lag)."""
        if self._step_ns is not None and t_ns <= self._step_ns:
            return  # not a new step
        self.progress.advance(t_ns - (self._step_ns if self._step_ns is not None else 0))
        self._step_ns = t_ns
        progress = self.progress.progress
        p = self.progress
        ref = reference_at(self.trajectory, t_ns * 1e-9, progress, p.held, p.rate, p.rate_dot,
                           p.corner_rate, self._alpha)
        self._reference_pub.publish(reference_bytes(t_ns, self.progress.progress_ns, ref))
        self.published += 1

        corners = self._corners
        if ((self._next_corner < len(corners) and progress >= corners[self._next_corner].progress)
                or (ref.finished and not self._ended)):
            self._publish_events(self._step_events(progress, ref.finished))

    def _step_events(self, progress: float, finished: bool) -> list[DiagnosticStatus]:
        events = []
        corners = self._corners
        while self._next_corner < len(corners) and progress >= corners[self._next_corner].progress:
            c = corners[self._next_corner]
            following = corners[c.index + 1].progress if c.index + 1 < len(corners) else 'none'
            events.append(event_status(
                'corner', f'corner {c.index} at ({c.x:g}, {c.y:g}): heading {c.heading_before:.4g} '
                f'-> {c.heading_after:.4g} rad',
                {'index': str(c.index), 'progress': c.progress, 'x': c.x, 'y': c.y,
                 'heading_before': c.heading_before, 'heading_after': c.heading_after,
                 'next_corner_progress': following}))
            self._next_corner += 1
        if finished and not self._ended:
            self._ended = True
            gx, gy = self.trajectory.goal
            events.append(event_status(
                'end', f'the reference reached the goal ({gx:g}, {gy:g})',
                {'progress': progress, 'duration': self.trajectory.duration, 'x': gx, 'y': gy,
                 'length': self.trajectory.length}))
        return events

    def _publish_events(self, statuses: list[DiagnosticStatus]):
        self._events_pub.publish(encode_events(self._step_ns or 0, statuses))

    # --- ~/hold ---------------------------------------------------------------------------------
    def _on_hold(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        progress = self.progress.progress
        changed = self.progress.set_held(request.data)
        state = 'held' if request.data else 'running'
        if changed:
            kind = 'hold' if request.data else 'release'
            self._publish_events([event_status(
                kind, f'reference {state} at progress {progress:.3f} s',
                {'progress': progress, 'stamp': (self._step_ns or 0) * 1e-9})])
        response.success = True
        response.message = (f'reference {state} at progress {progress:.9f} s'
                            + ('' if changed else ' (unchanged)'))
        return response


    # --- corner_rate ------------------------------------------------------------------------------
    def _on_set_parameters(self, parameters) -> SetParametersResult:
        """``corner_rate`` from the supervisor's rate resets (0: full rate), from the next advance."""
        for parameter in parameters:
            if parameter.name != 'corner_rate':
                continue
            value = parameter.value
            rate = None if value == 0.0 else float(value)
            progress = self.progress.progress
            try:
                changed = self.progress.set_corner_rate(rate)
            except (TypeError, ValueError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            if changed:
                self._publish_events([event_status(
                    'rate', f'corner rate {value:g} at progress {progress:.3f} s',
                    {'corner_rate': float(value), 'progress': progress,
                     'stamp': (self._step_ns or 0) * 1e-9})])
        return SetParametersResult(successful=True)


def main(args=None):
    return run_node(TrajectoryGeneratorNode, args, usage=lambda: node_usage(
        'wmr_trajectory', 'trajectory_generator', __doc__, TRAJECTORY_SCHEMA))


if __name__ == '__main__':
    sys.exit(main())
