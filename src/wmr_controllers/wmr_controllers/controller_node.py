"""The controller node: runs one controller kind (any of ``wmr_controllers.registry``: the entry
points of group ``wmr_controllers.kinds``, from whichever package publishes them) behind
``odom`` + ``reference`` -> ``wheel_torque_cmd``.

``ros2 run wmr_controllers controller --ros-args -r __node:=<name> --params-file ...`` runs the
kind its ``kind`` parameter names (the section ``<name>:`` of config/controllers.yaml);
``position_controller`` and ``heading_controller`` are the same node with the node name and the
default kind of Controller 1 and 2. The node:

* declares ``kind``, the kind's own schema and the shared robot / limits / period parameters, and
  refuses an unknown kind (or, in the named executables, a kind that is not theirs);
* feeds every ``wheel_states`` (wheel rates, torque applied over the last period) to the core's
  disturbance observer -- enabled or not (disabled, in batches), as the offline runner does for
  every controller;
* keeps the newest ``odom`` and the recent ``reference`` messages by stamp (the reference of
  step k+1 can come before the odom of step k); once it has the reference of the newest odom's
  stamp t_k, the observer has seen that stamp's ``wheel_states`` (only needed with disturbance
  compensation on), the node has the path (a kind whose ``needs_path`` is true: it follows the
  latched ``reference_path``), the node is enabled and the step is handed to it, publishes
  ``wheel_torque_cmd`` for that stamp, once;
* is a managed (lifecycle) node, as ros2_control's controllers are: it configures itself at its
  start (``configure`` builds the kind from its parameters, refusing bad ones), so it comes up
  ``inactive``; ``activate`` and ``deactivate`` (``~/change_state``, lifecycle_msgs/ChangeState)
  enable and disable it, and a user's lifecycle tools (``ros2 lifecycle get /position_controller``)
  see which controller is active. Both are idempotent (:func:`_idempotent`): a request resent after
  a lost answer finds the node in the state it asks for, and succeeds.

A step is handed to the node by the supervisor: step 0 by ``activate`` alone (nothing precedes
it), step k > 0 by the newest ``supervisor/handover`` it has from before t_k, when it names this
node. The supervisor publishes a hand-over (latched) only when the controller of the next step
changes: at start-up (stamp 0) and at a switch decided at step k (stamp t_k), after its
transitions have been answered. The service says who may command, the hand-over from which step: at a
switch decided at step k the newest hand-over before t_k names the outgoing controller, so the
incoming one answers from step k + 1, whatever order its messages, the hand-over and the activation
reach it in; and the outgoing one has been deactivated before the supervisor publishes the state
of step k, so before the plant can publish step k + 1. In lockstep that is never two controllers'
commands for one step. In real time the supervisor may lag behind the plant; the outgoing
controller then answers the steps it gets until its ``deactivate`` arrives.

While disabled it is not woken by its per-step inputs (they belong to a hidden node,
``_<name>_inputs``, that is in the executor only while this node is active): it takes what has
arrived every ``DRAIN_PERIOD`` (10 ms: short bursts, which in real time do not hold up the
loop), feeding each ``wheel_states`` to the observer in order, and
once more at ``activate``, so it can answer at once: if the newest step is complete, handed to it
and not yet answered by it, the node answers it in the transition's callback.
That is what gives step 0 its command when the supervisor activates the initial controller after
the plant has published the first step. No other controller can have answered a step handed to this
one: each hand-over names one controller, so the node does not listen to ``wheel_torque_cmd``,
nor does it take the per-step ``supervisor/state`` in a callback.

Fail-safe: the node commands no step more than ``supervisor_timeout`` (simulated time) after the
step at which it last received a new ``supervisor/state`` -- a supervisor stuck or gone stops the
commands, and the plant then applies zero torque after its ``command_timeout``. A supervisor that
lags behind the plant (real time) but still publishes does not: what counts is that states keep
coming, not their stamps. In lockstep each step follows its predecessor's state, so it never
fires. The state is read on the step's path
only: a depth-1 reader on a hidden node (``_<name>_supervision``) that no executor spins, taken
once for each command the node is about to publish (one take, no wake-up); composed, the loop's
bus hands each state over (wmr_common.intra). Once the bring-up's
latched ``graph_events`` reports the supervisor gone, the node stops commanding at once.
"""
from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
from lifecycle_msgs.msg import State, Transition
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from wmr_common.codec import (CodecError, decode_graph_events, decode_handover, decode_odom,
                              decode_path,
                              decode_reference, decode_wheel_states, leading_stamp_ns,
                              torque_command_bytes)
from wmr_common.intra import bus_of
from wmr_common.node_support import (LATCHED_QOS, declare_schema, given_parameters, node_usage,
                                     run_node, step_publisher, step_subscription, take_waiting)
from wmr_common.params import ConfigError
from wmr_common.shared import SHARED

from .registry import (controller_schema, controller_values, kind_parameter, kinds,
                       make_controller)

_NO_STAMP = -1
DRAIN_PERIOD = 0.01  # s (wall) between two takes of a disabled controller's inputs (at 50 ms,
# its burst of observer updates held up the real-time loop at every take)
_HANDOVERS_KEPT = 64  # recent supervisor/handover stamps (and whether they name this node)
_REFERENCES_KEPT = 8  # recent references (the newest may be a step ahead of the newest odom)
# The newest supervisor state only, taken when a command is about to go out.
_NEWEST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)


# activate and deactivate: the state each leads to (a request for it there succeeds at once)
_GOAL_STATE = {Transition.TRANSITION_ACTIVATE: State.PRIMARY_STATE_ACTIVE,
               Transition.TRANSITION_DEACTIVATE: State.PRIMARY_STATE_INACTIVE}


class ControllerNode(LifecycleNode):
    """One controller core behind ``/odom`` + ``/reference`` -> ``/wheel_torque_cmd``.

    Parameters
    ----------
    node_name : default ``<kind>_controller`` for a named kind, else ``controller``; a
        ``__node`` remapping overrides it.
    kind : the kind a named executable runs (the ``kind`` parameter, if given, must equal it);
        None: the ``kind`` parameter chooses any kind there is (``registry.kinds``).
    **kwargs : passed to :class:`rclpy.lifecycle.LifecycleNode` (context, parameter_overrides,
        ...).

    Raises
    ------
    ConfigError for a bad parameter (name and reason in the message).
    """

    def __init__(self, node_name: str | None = None, *, kind: str | None = None, **kwargs):
        super().__init__(node_name or (f'{kind}_controller' if kind else 'controller'), **kwargs)
        name = self.get_name()
        chosen = controller_values(given_parameters(self), name, kind or '')['kind']
        if kind is not None and chosen != kind:
            raise ConfigError('kind', f"this executable runs the {kind!r} controller, the "
                              f"parameter says {chosen!r}", name)
        values = self._values = declare_schema(self, controller_schema(chosen) + SHARED)
        self.kind = chosen
        self.enabled = False
        _idempotent(self)
        self._refused: ConfigError | None = None
        self.trigger_configure()  # the kind built: inactive
        if self._refused is not None:
            raise self._refused
        # The observer's estimate enters the torques only with compensation on; without it the
        # node does not wait for /wheel_states.
        self._needs_wheels = self.core.needs_wheel_states
        # A path follower (``needs_path``) gets /reference_path (latched) before its first command.
        self._needs_path = self.core.needs_path
        self._has_path = False
        self.commands_published = 0
        # The newest odom and the recent references as received (CDR bytes), decoded only for the
        # step this node answers: a disabled controller never pays for their conversion. The
        # reference of step k+1 may come before the odom of step k (the generator publishes it on
        # the supervisor's state of step k), so references are kept by stamp.
        self._odom: bytes | None = None
        self._odom_ns = _NO_STAMP
        self._references: dict[int, bytes] = {}
        self._observed_ns = _NO_STAMP  # newest /wheel_states fed to the observer
        self._answered_ns = _NO_STAMP  # newest stamp this node has answered
        self._handovers: dict[int, bool] = {}  # stamp -> whether that hand-over names this node
        self._publisher = step_publisher(self, JointState, 'wheel_torque_cmd')
        # The per-step inputs live on a node of their own (hidden: its name starts with '_'), which
        # is in the executor only while this node is active: an inactive controller is not woken
        # three times a step, it takes what has arrived every DRAIN_PERIOD (and at activate).
        # That node takes no command-line arguments (a __node remapping would rename it too);
        # its topics are this node's, resolved with this node's remappings.
        self._inputs = Node(f'_{name}_inputs', namespace=self.get_namespace(),
                            context=self.context, use_global_arguments=False, enable_rosout=False,
                            start_parameter_services=False)
        self._input_subscriptions = [
            step_subscription(self._inputs, msg_type, topic, callback, name_node=self)
            for msg_type, topic, callback in (
                (JointState, 'wheel_states', self._on_wheel_states),
                (Odometry, 'odom', self._on_odom),
                (MultiDOFJointTrajectory, 'reference', self._on_reference))]
        self.create_timer(DRAIN_PERIOD, self._on_drain_timer,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_subscription(DiagnosticArray, 'supervisor/handover', self._on_handover,
                                 LATCHED_QOS)
        if self._needs_path:
            self.create_subscription(Path, 'reference_path', self._on_path, LATCHED_QOS)
        # Fail-safe: the supervisor's newest state, taken on the step's path (never spun).
        self._supervisor_timeout_ns = round(values['supervisor_timeout'] * 1e9)
        self._supervised_ns = -1      # newest supervisor state taken
        self._fresh_at_ns = 0         # the step answered when a new one was last taken
        self._supervisor_gone: str | None = None
        self.halted_steps = 0         # steps not commanded for want of supervision
        self._supervision = Node(f'_{name}_supervision', namespace=self.get_namespace(),
                                 context=self.context, use_global_arguments=False,
                                 enable_rosout=False, start_parameter_services=False)
        self._newest_state: bytes | None = None   # composed: the bus hands each state here
        self._state_on_bus = bus_of(self.context) is not None
        if not self._state_on_bus:
            self._supervisor_state = self._supervision.create_subscription(
                DiagnosticArray, self.resolve_topic_name('supervisor/state'), lambda _: None,
                _NEWEST_QOS, raw=True)
        else:
            self._supervisor_state = step_subscription(
                self._supervision, DiagnosticArray, 'supervisor/state', self._keep_state,
                name_node=self)
        self.create_subscription(DiagnosticArray, 'graph_events', self._on_graph_events,
                                 LATCHED_QOS)
        self.get_logger().info(f'{chosen} controller ready, inactive ({self.core.describe()})')

    # --- callbacks -------------------------------------------------------------------------------
    def _on_odom(self, data: bytes) -> None:
        ns = leading_stamp_ns(data)
        if ns >= self._odom_ns:
            self._odom, self._odom_ns = data, ns
            self._answer()

    def _on_reference(self, data: bytes) -> None:
        self._references[leading_stamp_ns(data)] = data
        if len(self._references) > _REFERENCES_KEPT:
            del self._references[min(self._references)]
        self._answer()

    def _on_path(self, msg: Path) -> None:
        if self._has_path:
            return  # published once; a repeat carries the same path
        try:
            points = decode_path(msg).points
            self.core.set_path(points)
        except (CodecError, ValueError) as exc:
            self.get_logger().error(f'reference_path refused ({exc}): no commands without a path')
            return
        self._has_path = True
        self._answer()

    def _on_wheel_states(self, data: bytes) -> None:
        ns = leading_stamp_ns(data)
        if ns <= self._observed_ns:
            return
        try:
            rate, effort = decode_wheel_states(data)
        except CodecError as exc:
            self.get_logger().warn(f'wheel_states without two joints\' rates and efforts ({exc}): '
                                   'ignored', throttle_duration_sec=5.0)
            return
        self.core.observe(ns * 1e-9, rate.right, rate.left, (effort.right, effort.left))
        self._observed_ns = ns
        self._answer()

    def _on_handover(self, msg: DiagnosticArray) -> None:
        handover = decode_handover(msg)
        if handover is None:
            self.get_logger().warn('supervisor/handover without a handover status naming a '
                                   'controller: ignored', throttle_duration_sec=5.0)
            return
        ns, controller = handover
        self._handovers[ns] = controller == self.get_name()
        if len(self._handovers) > _HANDOVERS_KEPT:
            del self._handovers[min(self._handovers)]
        self._answer()

    def _on_graph_events(self, msg: DiagnosticArray) -> None:
        for gone in decode_graph_events(msg):
            if gone.node == 'supervisor' and self._supervisor_gone is None:
                self._supervisor_gone = gone.what
                self.get_logger().warn(f'graph_events: supervisor gone ({gone.what}): no further '
                                       'commands')
            elif gone.node == 'plant':
                self.get_logger().warn(f'graph_events: plant gone ({gone.what})',
                                       once=True)

    def _keep_state(self, data: bytes) -> None:
        self._newest_state = data

    def _take_state(self) -> bytes | None:
        """The supervisor state received since the last take, if any (the newest)."""
        if self._state_on_bus:
            data, self._newest_state = self._newest_state, None
            return data
        taken = self._supervisor_state.handle.take_message(DiagnosticArray, True)
        return None if taken is None else taken[0]

    def _supervised(self, ns: int) -> bool:
        """Whether step ``ns`` is within ``supervisor_timeout`` of the newest supervisor state
        (taken now: one take of a depth-1 reader)."""
        if self._supervisor_gone is not None:
            return False
        data = self._take_state()
        if data is not None:
            stamp = leading_stamp_ns(data)
            if stamp > self._supervised_ns:
                self._supervised_ns, self._fresh_at_ns = stamp, ns
        if ns - self._fresh_at_ns <= self._supervisor_timeout_ns:
            return True
        if self.halted_steps == 0:
            self.get_logger().error(
                f'no new supervisor/state for {(ns - self._fresh_at_ns) * 1e-9:.3f} s of simulated '
                f'time (the newest, t = {self._supervised_ns * 1e-9:.3f} s, came at step t = '
                f'{self._fresh_at_ns * 1e-9:.3f} s; supervisor_timeout '
                f'{self._supervisor_timeout_ns * 1e-9:g} s): no command from t = {ns * 1e-9:.3f} s')
        return False

    def _handed(self, ns: int) -> bool:
        """Whether step ``ns`` is handed to this node: step 0 always; a later one when the newest
        hand-over seen from before it names this node."""
        if ns == 0:
            return True
        earlier = [stamp for stamp in self._handovers if stamp < ns]
        return bool(earlier) and self._handovers[max(earlier)]

    # --- the lifecycle ---------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Build the kind from the parameters the node read at its start (a refusal: FAILURE, the
        reason kept)."""
        try:
            self.core = make_controller(self._values)
        except ConfigError as exc:
            self._refused = exc
            return TransitionCallbackReturn.FAILURE
        self._needs_wheels = self.core.needs_wheel_states
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._set_enabled(True)
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._set_enabled(False)
        return super().on_deactivate(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.enabled:
            self._set_enabled(False)
        return super().on_shutdown(state)

    def _set_enabled(self, value: bool) -> None:
        self.enabled = value
        executor = self.executor
        if executor is not None:  # a transition requested over ~/change_state: spinning
            if value:
                self._take_inputs()  # the observer current, the newest step in
                executor.add_node(self._inputs)  # from now on each message as it comes
            else:
                executor.remove_node(self._inputs)
        self._answer()  # the pending step, if nobody has answered it yet

    def _on_drain_timer(self) -> None:
        if not self.enabled:  # enabled, the inputs node is in the executor
            self._take_inputs()

    def _take_inputs(self) -> None:
        """Take every input that has arrived, in order (the observer sees every /wheel_states,
        the newest /odom and /reference are kept)."""
        for subscription in self._input_subscriptions:
            take_waiting(subscription)

    # --- the step --------------------------------------------------------------------------------
    def _answer(self) -> None:
        """Publish the command for the newest complete stamp, if it is handed to this node and has
        no command yet."""
        ns = self._odom_ns
        reference = self._references.get(ns)
        if (not self.enabled or reference is None or ns <= self._answered_ns
                or (self._needs_wheels and ns != self._observed_ns)
                or (self._needs_path and not self._has_path) or not self._handed(ns)):
            return
        if not self._supervised(ns):
            self._answered_ns = ns
            self.halted_steps += 1
            return
        tau_r, tau_l = self.core.torques(decode_odom(self._odom), decode_reference(reference))
        self._answered_ns = ns
        self._publisher.publish(torque_command_bytes(ns, tau_r, tau_l))
        self.commands_published += 1

    def destroy_node(self) -> None:
        """Destroy the node and log how many commands it published (after the destruction, so
        that the line is printed even when a signal has already shut the context down)."""
        if self.enabled and self.executor is not None:
            try:
                self.executor.remove_node(self._inputs)
            except Exception:  # noqa: BLE001 - an executor already shut down holds no node
                pass
        self._inputs.destroy_node()
        self._supervision.destroy_node()
        super().destroy_node()
        # rclpy's LifecycleNode leaves its state machine, and with it the lifecycle services, to
        # the garbage collector: a node destroyed in a process that goes on (the composed loop, a
        # test) would still offer change_state
        self._state_machine.destroy_when_not_in_use()
        self.get_logger().info(f'{self.commands_published} torque commands published')


def _idempotent(node: LifecycleNode) -> None:
    """Make ``node``'s ``~/change_state`` answer an ``activate`` of an active node, or a
    ``deactivate`` of an inactive one, with success at once (the request finds the node in the
    state it asks for): the supervisor sends a request again when its answer is lost. Any other
    transition that is not available from the current state is answered with ``success = false``
    (rclpy's own handler raises out of the executor's spin there, which would end every node of
    the composed loop)."""
    service = node._service_change_state
    handle = service.callback

    def change_state(request, response):
        transition = request.transition.id
        if not request.transition.label and _GOAL_STATE.get(transition) == \
                node._state_machine.current_state[0]:
            response.success = True
            return response
        try:
            return handle(request, response)
        except Exception as exc:  # noqa: BLE001 -- rclpy's RCLError: the transition is not there
            node.get_logger().warn(f'change_state refused: {exc}')
            response.success = False
            return response
    service.callback = change_state


def main_for(kind: str | None, args=None) -> int:
    """``main`` of an executable that runs the ``kind`` controller (None: the kind the ``kind``
    parameter names); returns the exit status."""
    executable = {None: 'controller', 'position': 'position_controller',
                  'heading': 'heading_controller'}.get(kind, 'controller')
    return run_node(lambda: ControllerNode(kind=kind), args, usage=lambda: _usage(executable, kind))


def _usage(executable: str, kind: str | None) -> str:
    shown = (kind,) if kind else kinds()
    notes = ('The node runs the controller kind its `kind` parameter names (the kinds found: '
             f"{', '.join(kinds())}); its section is /**/<node>: of config/controllers.yaml, so "
             'the node name chooses it: -r __node:=NAME (scripts/run_controller.sh NAME).')
    names: dict = {}
    for k in shown:
        try:
            schema = controller_schema(k)[1:]
        except ConfigError as exc:  # a plugin that does not import: named, its parameters not
            notes += f' Kind {k!r}: {exc.reason}.'
            continue
        for p in schema:
            names.setdefault(p.name, p)
    return node_usage('wmr_controllers', executable, __doc__,
                      (kind_parameter(shown[0]),) + tuple(names.values()), notes)


def main(args=None) -> int:
    """``controller``: any kind (``registry.kinds``), chosen by the ``kind`` parameter."""
    return main_for(None, args)


def position_main(args=None) -> int:
    """``position_controller``: Controller 1 (output P_c, eq. 9), node ``position_controller``."""
    return main_for('position', args)


def heading_main(args=None) -> int:
    """``heading_controller``: Controller 2 (output (eta, phi), eq. 11), node ``heading_controller``."""
    return main_for('heading', args)


if __name__ == '__main__':
    sys.exit(main())
