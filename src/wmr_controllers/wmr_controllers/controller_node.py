"""The node that runs one trajectory-tracking controller core (``wmr_controllers.controllers``).

``position_controller`` (Controller 1) and ``heading_controller`` (Controller 2) are this class with
a different ``kind``. The node:

* declares :data:`~wmr_controllers.controllers.CONTROLLER_SCHEMA` (``kind``, ``kp``, ``kd``,
  ``disturbance_compensation``, ``disturbance_gain``) and the shared robot / limits / period
  parameters, and refuses a ``kind`` that is not the executable's;
* feeds every ``/wheel_states`` (wheel rates, torque applied over the last period) to the core's
  disturbance observer -- enabled or not, as the offline runner does for every controller;
* keeps the newest ``/odom`` and ``/reference`` (by stamp); when both carry the same stamp t_k,
  the observer has seen that stamp's ``/wheel_states`` (only needed with disturbance compensation
  on), the node is enabled and the step is handed to it, publishes ``/wheel_torque_cmd`` for that
  stamp, once;
* offers ``~/enable`` (std_srvs/SetBool), idempotent, and starts disabled.

A step is handed to the node by the supervisor: step 0 by ``enable(true)`` alone (no state precedes
it), step k > 0 by the newest ``/supervisor/state`` it has seen from before t_k, when that state's
``next_controller`` names this node. The service says who may command, the state says from which
step: at a switch decided at step k every state before t_k names the outgoing controller, so the
incoming one answers from step k + 1 (the state of k names it), whatever order its messages and
the enable call reach it in. In lockstep that is never two controllers' commands for one step. In
real time the supervisor may skip steps under load, which is why the newest earlier state, not
exactly that of step k - 1, hands a step over.

While disabled it keeps receiving, so on ``enable(true)`` it can answer at once: if the newest step
is complete, handed to it and unanswered on ``/wheel_torque_cmd``, the node answers it in the
service callback. That is what gives step 0 its command when the supervisor enables the initial
controller after the plant has published the first step.

The helpers :func:`stamp_nanoseconds`, :func:`stamp_seconds`, :func:`measurement_from_odom` and
:func:`reference_from_message` turn the interface's messages into the cores' numbers; the
supervisor node uses the same ones.
"""
from __future__ import annotations

from dataclasses import replace

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool
from trajectory_msgs.msg import MultiDOFJointTrajectory

from wmr_common.conventions import (RIGHT_WHEEL_JOINT, WHEEL_JOINTS, Measurement, Reference,
                                    reference_from_fields)
from wmr_common.node_support import STEP_QOS, declare_schema, run_node
from wmr_common.params import ConfigError
from wmr_common.shared import SHARED, Limits, RobotParams

from .controllers import CONTROLLER_SCHEMA, make_controller

_NO_STAMP = -1
_STATES_KEPT = 64  # recent /supervisor/state stamps (and whether they name this node)


def stamp_nanoseconds(stamp) -> int:
    """A builtin_interfaces/Time as integer nanoseconds: the key by which messages are matched."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def stamp_seconds(stamp) -> float:
    """A builtin_interfaces/Time (or Duration) as float seconds, the time the cores see:
    integer nanoseconds times 1e-9, the same number the offline runner computes for step k
    (``k * period_ns * 1e-9``; ``sec + nanosec * 1e-9`` differs from it in the last bit for
    about 40 % of the stamps)."""
    return (stamp.sec * 1_000_000_000 + stamp.nanosec) * 1e-9


def measurement_from_odom(msg: Odometry) -> Measurement:
    """The :class:`Measurement` one ``/odom`` message carries (pose of P_o, twist in base_link)."""
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    twist = msg.twist.twist
    return Measurement.from_odom_fields(stamp_seconds(msg.header.stamp), p.x, p.y, q.x, q.y, q.z,
                                        q.w, twist.linear.x, twist.angular.z)


def reference_from_message(msg: MultiDOFJointTrajectory, finished: bool = False) -> Reference:
    """The :class:`Reference` carried by one ``/reference`` message (its single point).

    ``progress`` is the point's time_from_start. ``finished`` is not in the message (it needs the
    trajectory's duration from ``/reference_path``); no controller or guard reads it.
    """
    point = msg.points[0]
    pose, vel, acc = point.transforms[0], point.velocities[0], point.accelerations[0]
    t, r = pose.translation, pose.rotation
    return reference_from_fields(stamp_seconds(msg.header.stamp),
                                 stamp_seconds(point.time_from_start), finished,
                                 t.x, t.y, r.x, r.y, r.z, r.w, vel.linear.x, vel.linear.y,
                                 vel.angular.z, acc.linear.x, acc.linear.y, acc.angular.z)


def controller_schema(kind: str):
    """CONTROLLER_SCHEMA with ``kind`` defaulting to the executable's own kind."""
    return tuple(replace(p, default=kind) if p.name == 'kind' else p for p in CONTROLLER_SCHEMA)


class ControllerNode(Node):
    """One controller core behind ``/odom`` + ``/reference`` -> ``/wheel_torque_cmd``.

    Parameters
    ----------
    kind : the controller this executable runs ('position' or 'heading'); the ``kind`` parameter,
        if given, must equal it.
    node_name : default ``<kind>_controller``.
    **kwargs : passed to :class:`rclpy.node.Node` (context, parameter_overrides, ...).

    Raises
    ------
    ConfigError for a bad parameter (name and reason in the message).
    """

    def __init__(self, kind: str, node_name: str | None = None, **kwargs):
        super().__init__(node_name or f'{kind}_controller', **kwargs)
        values = declare_schema(self, controller_schema(kind) + SHARED)
        if values['kind'] != kind:
            raise ConfigError('kind', f"this executable runs the {kind!r} controller, the "
                              f"parameter says {values['kind']!r}", self.get_name())
        self.kind = kind
        self.core = make_controller(kind, RobotParams.from_values(values),
                                    Limits.from_values(values), values['kp'], values['kd'],
                                    values['control_period'], values['disturbance_compensation'],
                                    values['disturbance_gain'])
        # The observer's estimate enters the torques only with compensation on; without it the
        # node does not wait for /wheel_states.
        self._needs_wheels = bool(values['disturbance_compensation'])
        self.enabled = False
        self.commands_published = 0
        self._odom: Odometry | None = None
        self._odom_ns = _NO_STAMP
        self._reference: MultiDOFJointTrajectory | None = None
        self._reference_ns = _NO_STAMP
        self._observed_ns = _NO_STAMP  # newest /wheel_states fed to the observer
        self._answered_ns = _NO_STAMP  # newest stamp with a command on /wheel_torque_cmd (anyone's)
        self._states: dict[int, bool] = {}  # stamp -> whether that state names this node
        self._publisher = self.create_publisher(JointState, 'wheel_torque_cmd', STEP_QOS)
        self.create_subscription(Odometry, 'odom', self._on_odom, STEP_QOS)
        self.create_subscription(MultiDOFJointTrajectory, 'reference', self._on_reference, STEP_QOS)
        self.create_subscription(JointState, 'wheel_states', self._on_wheel_states, STEP_QOS)
        self.create_subscription(JointState, 'wheel_torque_cmd', self._on_command, STEP_QOS)
        self.create_subscription(DiagnosticArray, 'supervisor/state', self._on_supervisor_state,
                                 STEP_QOS)
        self.create_service(SetBool, '~/enable', self._on_enable)
        self.get_logger().info(
            f'{kind} controller ready, disabled (kp={values["kp"]}, kd={values["kd"]}, '
            f'disturbance compensation {"on" if self._needs_wheels else "off"})')

    # --- callbacks -------------------------------------------------------------------------------
    def _on_odom(self, msg: Odometry) -> None:
        ns = stamp_nanoseconds(msg.header.stamp)
        if ns >= self._odom_ns:
            self._odom, self._odom_ns = msg, ns
            self._answer()

    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        ns = stamp_nanoseconds(msg.header.stamp)
        if ns >= self._reference_ns:
            self._reference, self._reference_ns = msg, ns
            self._answer()

    def _on_wheel_states(self, msg: JointState) -> None:
        ns = stamp_nanoseconds(msg.header.stamp)
        if ns <= self._observed_ns:
            return
        rate, effort = msg.velocity, msg.effort
        if len(msg.name) != 2 or len(rate) != 2 or len(effort) != 2:
            self.get_logger().warn('/wheel_states without two joints\' rates and efforts: ignored',
                                   throttle_duration_sec=5.0)
            return
        r, l = (0, 1) if msg.name[0] == RIGHT_WHEEL_JOINT else (1, 0)
        self.core.observe(ns * 1e-9, rate[r], rate[l], (effort[r], effort[l]))
        self._observed_ns = ns
        self._answer()

    def _on_command(self, msg: JointState) -> None:
        ns = stamp_nanoseconds(msg.header.stamp)
        if ns > self._answered_ns:
            self._answered_ns = ns

    def _on_supervisor_state(self, msg: DiagnosticArray) -> None:
        if not msg.status:
            return
        name = self.get_name()
        self._states[stamp_nanoseconds(msg.header.stamp)] = any(
            kv.key == 'next_controller' and kv.value == name for kv in msg.status[0].values)
        if len(self._states) > _STATES_KEPT:
            del self._states[min(self._states)]
        self._answer()

    def _handed(self, ns: int) -> bool:
        """Whether step ``ns`` is handed to this node: step 0 always; a later one when the newest
        state seen from before it names this node."""
        if ns == 0:
            return True
        earlier = [stamp for stamp in self._states if stamp < ns]
        return bool(earlier) and self._states[max(earlier)]

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        state = 'enabled' if request.data else 'disabled'
        response.success = True
        if request.data == self.enabled:
            response.message = f'already {state}'
            return response
        self.enabled = request.data
        response.message = state
        self._answer()  # the pending step, if nobody has answered it yet
        return response

    # --- the step --------------------------------------------------------------------------------
    def _answer(self) -> None:
        """Publish the command for the newest complete stamp, if it is handed to this node and has
        no command yet."""
        ns = self._odom_ns
        if (not self.enabled or ns != self._reference_ns or ns <= self._answered_ns
                or (self._needs_wheels and ns != self._observed_ns) or not self._handed(ns)):
            return
        tau_r, tau_l = self.core.torques(measurement_from_odom(self._odom),
                                         reference_from_message(self._reference))
        msg = JointState()
        msg.header.stamp = self._odom.header.stamp
        msg.name = list(WHEEL_JOINTS)
        msg.effort = [tau_r, tau_l]
        self._answered_ns = ns
        self._publisher.publish(msg)
        self.commands_published += 1

    def destroy_node(self) -> None:
        """Destroy the node and log how many commands it published (after the destruction, so
        that the line is printed even when a signal has already shut the context down)."""
        super().destroy_node()
        self.get_logger().info(f'{self.commands_published} torque commands published')


def main_for(kind: str, args=None) -> int:
    """``main`` of the executable that runs the ``kind`` controller; returns the exit status."""
    return run_node(lambda: ControllerNode(kind), args)
