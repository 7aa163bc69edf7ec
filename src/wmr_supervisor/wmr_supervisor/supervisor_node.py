"""The supervisor node: runs the hybrid automaton (``wmr_supervisor.automaton``) on the graph and
keeps one controller active at a time through the controllers' lifecycles (each controller node
is a managed node: ``/<controller>/change_state``, ``activate`` and ``deactivate``).

Start-up (a coroutine driven by the futures it awaits; nothing blocks the executor):

1. for every controller the modes name, read ``kind`` and that kind's parameters from that node
   (``<controller>/get_parameters``) and build a local controller core from the controller
   registry, used only to evaluate the Lyapunov functions ``V.<mode>`` -- the gains have one home;
   a core that follows the path (``needs_path``) gets the latched ``/reference_path`` first;
   when a guard reads a corner signal, read the trajectory's parameters from the generator
   (``trajectory_generator/get_parameters``) and build the trajectory core for its corners;
2. wait for every ``/<controller>/change_state`` service and, when an edge carries a hold reset, for
   ``/trajectory_generator/hold``, a rate reset, for ``/trajectory_generator/set_parameters``;
3. ``deactivate`` on every controller but the initial mode's, then ``activate`` on that one (both
   idempotent on the controllers: a controller already inactive is answered with success).

Each wait and each call is allowed ``service_timeout`` s of wall time (each call three times that
at the start-up, where a starved machine can take long to match a new client); a call without an
answer after 1 s is sent again (a request can be lost while discovery completes). Only then are steps
processed, strictly in stamp order, one at a time (docs/architecture.md, lockstep step 4). A
start-up that fails is a fault: published, logged, and -- when the node runs as its own process --
the end of it, with exit status 1. A call that fails or times out later is a fault too: the automaton
stops switching, ``/supervisor/state`` says ``fault: <reason>`` with level ERROR, and the node
keeps publishing its state every step so that the graph does not stall. docs/nodes_control.md has
the details.

A controller the modes name whose process has exited, as the bring-up's latched ``graph_events``
reports it, is a fault at once (``controller 'x' is gone: its process x exited with status 137
(killed by SIGKILL) (graph_events)``), published with the next state; without ``graph_events``
(a node started by hand) the active controller's ``change_state`` service vanishing at its DDS lease
is the fault, as is a switch's call that gets no answer.
"""
from __future__ import annotations

import functools
import math
import time
import traceback
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.exceptions import NameValidationException
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.task import Future
from sensor_msgs.msg import JointState
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from std_srvs.srv import SetBool
from trajectory_msgs.msg import MultiDOFJointTrajectory

from wmr_common.codec import (CodecError, SupervisorState, decode_graph_events, decode_odom,
                              decode_path,
                              decode_reference, encode_handover, encode_supervisor_state,
                              leading_stamp_ns)
from wmr_common import intra
from wmr_common.node_support import (LATCHED_QOS, GraphEvents, declare_schema, given_parameters,
                                     node_usage, run_node, step_publisher, step_subscription)
from wmr_common.params import ConfigError
from wmr_common.protocol import KNOWN_RESETS, RESET_HOLD, parse_rate_reset
from wmr_common.shared import SHARED
from wmr_controllers.interface import Controller
from wmr_controllers.registry import controller_schema, controller_values, make_controller

from wmr_trajectory.trajectories import TRAJECTORY_SCHEMA, make_trajectory

from .automaton import (SUPERVISOR_STATIC_SCHEMA, Decision, Supervisor, TransitionRecord,
                        load_automaton, supervisor_schema)
from .signals import CornerSignals, SignalComputer, corner_rate_of, signal_names

# Exit status after a fault (a start-up that could not complete, or a fault during the run).
EXIT_FAULT = 1
HOLD_SERVICE = 'trajectory_generator/hold'
GENERATOR = 'trajectory_generator'
_POLL = 0.05        # s (wall) between two looks at the graph while waiting for a service, and
                    # the period of the timer that ends waits whose time is up
_WAITING_NOTICE = 1.0  # s (wall) without a service after which the supervisor says it waits for it
# s (wall) without an answer after which a call is sent again (the earlier request stays pending;
# the first answer wins). A request sent while discovery is still completing can go unanswered
# (ros2/rmw_cyclonedds#74 describes the race; a get_parameters at start-up went unanswered for
# 10 s on a loaded test machine here), and every call here is idempotent: reading parameters,
# activate / deactivate (idempotent on the controller node), hold(x), corner_rate := x.
_RESEND = 1.0
# A call at the start-up, before the first step, is given this many times service_timeout: on a
# starved CI machine a start-up call to a controller went unanswered for 10 s although its ten
# requests reached the controller (the cause not shown; it fits rmw_fastrtps dropping an answer to
# a client whose response reader its server has not matched within 100 ms,
# ros2/rmw_fastrtps#467). Nothing waits on the start-up but the start of the run.
_STARTUP_CALLS = 3.0
_MAX_PENDING = 1000  # unmatched /odom or /reference messages kept (like the topics' history)


class _Resumed:
    """``await _Resumed(future)`` suspends a coroutine run by :func:`_drive` until ``future`` is
    done (an rclpy Future's own ``__await__`` only polls, which needs an executor's task loop)."""

    def __init__(self, future: Future):
        self.future = future

    def __await__(self):
        if not self.future.done():
            yield self.future


def _drive(coroutine, on_error, _done=None) -> None:
    """Run ``coroutine`` until it awaits a future that is not done, and again once that future is
    done (from the callback that completes it): an event-driven task without the executor's task
    machinery, which the EventsExecutor of the pinned rclpy does not offer for coroutines. An
    exception of the coroutine goes to ``on_error`` (a future's callbacks would only log it)."""
    try:
        future = coroutine.send(None)
    except StopIteration:
        return
    except Exception as exc:  # noqa: BLE001 - handed on, not swallowed
        on_error(exc)
        return
    future.add_done_callback(functools.partial(_drive, coroutine, on_error))


class _Unavailable:
    """Stands in for a controller whose gains could not be read: its V is NaN."""

    @staticmethod
    def lyapunov(measurement, reference) -> float:
        return math.nan


def _flag(value: bool) -> str:
    return 'true' if value else 'false'


class SupervisorNode(Node):
    """The automaton of the supervisor's parameters, driven by ``/odom`` + ``/reference``.

    Parameters
    ----------
    node_name : default ``supervisor``.
    exit_on_startup_failure : if True (what ``main`` passes), a start-up that fails publishes one
        fault state and shuts the node's context down, so that the process exits with status 1.
        If False (a node embedded in a larger process, e.g. a test), the node stays up in the
        fault mode and publishes a fault state every step.
    **kwargs : passed to :class:`rclpy.node.Node` (context, parameter_overrides, ...).

    Attributes
    ----------
    supervisor : the :class:`~wmr_supervisor.automaton.Supervisor` core.
    transitions : every TransitionRecord taken, oldest first.
    started : True once the start-up sequence has completed.

    Raises
    ------
    ConfigError for a bad parameter (an automaton that names an unknown mode, signal or reset, ...).
    """

    def __init__(self, node_name: str = 'supervisor', *, exit_on_startup_failure: bool = False,
                 **kwargs):
        super().__init__(node_name, **kwargs)
        name = self.get_name()
        values = declare_schema(self, supervisor_schema(given_parameters(self), name) + SHARED)
        self._shared = {p.name: values[p.name] for p in SHARED}
        signals = signal_names(values['automaton.modes'])
        self.automaton = load_automaton(values, signals, KNOWN_RESETS, name)
        try:
            self._scheme_corner_rate = corner_rate_of(self.automaton)
        except ValueError as exc:
            raise ConfigError('automaton.edges', str(exc), name) from None
        self._corner_rate: float | None = None  # set by the rate resets carried out
        self._corners: CornerSignals | None = None
        self._period = values['control_period']
        self.supervisor = Supervisor(self.automaton, values['mlf.abs_tolerance'],
                                     values['mlf.rel_tolerance'], self._period)
        self._d = values['robot.d']
        self._timeout = values['service_timeout']
        self._requests_sent = 0  # by the last _call, for its message
        self._exit_on_startup_failure = exit_on_startup_failure
        self.transitions: list[TransitionRecord] = []
        self.started = False
        self.crashed: Exception | None = None
        self._held = False
        self.enabled_controller: str | None = None  # the one this node has enabled, if any
        self._handed_to: str | None = None  # the controller the last /supervisor/handover named
        self._cores: dict[str, Controller] = {}
        self._signals: SignalComputer | None = None
        self._odom: dict[int, bytes] = {}       # stamp [ns] -> the odom of that step, as received
        self._reference: dict[int, bytes] = {}  # stamp [ns] -> its reference, as received
        self._commands: set[int] = set()
        self._command_waiters: dict[int, Future] = {}
        self._last_ns = -1
        self._wake: Future | None = None
        self._latest_ns = 0
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)

        self._change_state: dict = {}
        self._get_parameters: dict = {}
        for mode in self.automaton.modes.values():
            controller = mode.controller
            if controller in self._change_state:
                continue
            try:
                self._change_state[controller] = self.create_client(
                    ChangeState, f'{controller}/change_state')
                self._get_parameters[controller] = self.create_client(
                    GetParameters, f'{controller}/get_parameters')
            except NameValidationException as exc:
                reason = str(exc).splitlines()[0].rstrip(':')  # rclpy adds the name and a caret
                raise ConfigError(f'automaton.mode.{mode.name}.controller',
                                  f'{controller!r} is not a valid node name ({reason})',
                                  name) from None
        resets = [reset for edge in self.automaton.edges for reset in edge.reset]
        uses_hold = any(reset in RESET_HOLD for reset in resets)
        uses_rate = any(reset not in RESET_HOLD for reset in resets)
        self._hold = self.create_client(SetBool, HOLD_SERVICE) if uses_hold else None
        self._rate = self.create_client(SetParameters, f'{GENERATOR}/set_parameters') \
            if uses_rate else None
        self._generator_parameters = self.create_client(
            GetParameters, f'{GENERATOR}/get_parameters') \
            if self._scheme_corner_rate is not None else None
        # /supervisor/state gets its publisher when the start-up is over: the plant starts the first
        # step's timeout only once that topic has a publisher.
        self._state_publisher: Any = None     # Publishers, created at the end of the start-up
        self._handover_publisher: Any = None
        # Taken raw and decoded by the codec: only the numbers the signals need.
        step_subscription(self, Odometry, 'odom', self._on_odom)
        step_subscription(self, MultiDOFJointTrajectory, 'reference', self._on_reference)
        step_subscription(self, JointState, 'wheel_torque_cmd', self._on_command)
        # The path (latched, once a run): a controller kind that follows it (``needs_path``) needs
        # it for its V too.
        self._path: Path | None = None
        self.create_subscription(Path, 'reference_path', self._on_path, LATCHED_QOS)
        # The bring-up's report of the processes that exited (latched, rare: nothing per step).
        self._gone: set[str] = set()
        self._graph_events = GraphEvents(self, self._on_graph_events)
        # The coroutine that runs start-up and then the steps is driven by the futures it awaits
        # (_drive): each callback that completes one resumes it, so a step is processed in the
        # callback of the message that completes it. A wall timer ends the waits that time out.
        self._deadlines: dict[Future, float] = {}  # wake-up futures of pending waits -> deadline
        self.create_timer(_POLL, self._on_deadline_timer, clock=self._wall)
        self._start_timer = self.create_timer(0.0, self._start, clock=self._wall)

    # --- messages --------------------------------------------------------------------------------
    def _on_odom(self, data: bytes) -> None:
        ns = leading_stamp_ns(data)
        if ns > self._last_ns:
            self._odom[ns] = data
            self._latest_ns = ns
            if len(self._odom) > _MAX_PENDING:
                del self._odom[min(self._odom)]
            self._wake_up()

    def _on_reference(self, data: bytes) -> None:
        ns = leading_stamp_ns(data)
        if ns > self._last_ns:
            self._reference[ns] = data
            if len(self._reference) > _MAX_PENDING:
                del self._reference[min(self._reference)]
            self._wake_up()

    def _on_path(self, msg: Path) -> None:
        self._path = msg

    def _on_graph_events(self, msg: DiagnosticArray) -> None:
        """A process exited: a controller of the modes gone is a fault at once."""
        for gone in decode_graph_events(msg):
            if gone.node in self._gone or gone.node == self.get_name():
                continue
            self._gone.add(gone.node)
            self.get_logger().warn(f'graph_events: {gone.node} gone ({gone.what})')
            if gone.node in self._change_state:
                self._fault(f'controller {gone.node!r} is gone: {gone.what} (graph_events)')

    def _on_command(self, data: bytes) -> None:
        ns = leading_stamp_ns(data)
        if ns < self._last_ns:
            return
        self._commands.add(ns)
        if len(self._commands) > _MAX_PENDING:
            self._commands = {s for s in self._commands if s >= self._last_ns}
        for stamp, waiter in list(self._command_waiters.items()):  # a waiter resumes the step at once
            if stamp <= ns and not waiter.done():
                waiter.set_result(True)

    def _wake_up(self) -> None:
        if self._wake is not None and not self._wake.done():
            self._wake.set_result(None)

    # --- the coroutine ---------------------------------------------------------------------------
    def _start(self) -> None:
        self._start_timer.cancel()
        _drive(self._run(), self._on_crash)

    def _on_crash(self, exc: Exception) -> None:
        """A bug in the step coroutine: log it with its traceback and end the node (status 1)."""
        self.crashed = exc
        self.get_logger().error('the supervisor stopped on an error: ' + ''.join(
            traceback.format_exception(exc)).rstrip())
        self.context.try_shutdown()

    async def _run(self) -> None:
        reason = await self._start_up()
        self._handover_publisher = self.create_publisher(DiagnosticArray, 'supervisor/handover',
                                                         LATCHED_QOS)
        # the initial controller, from step 1 on (step 0: its activation alone)
        self._hand_over(0, self.automaton.initial_mode)
        self._state_publisher = step_publisher(self, DiagnosticArray, 'supervisor/state')
        if reason is None and not await self._wait_until(self._state_matched, self._call_budget()):
            self.get_logger().warn(
                'supervisor/state: not every controller\'s reader had matched it within '
                f'{self._call_budget():g} s; stepping on (a controller that does not see the '
                'states stops commanding after its supervisor_timeout)')
        self._signals = SignalComputer(self._d, self._period, {
            name: self._cores.get(mode.controller, _Unavailable())
            for name, mode in self.automaton.modes.items()}, self._corners)
        if reason is not None:
            self._fault(f'start-up: {reason}')
            if self._exit_on_startup_failure:
                self._publish_startup_fault()
                self.context.try_shutdown()
                return
        else:
            self.started = True
            self.get_logger().info(
                f'started in mode {self.automaton.initial_mode!r} '
                f'({self.automaton.modes[self.automaton.initial_mode].controller} active)')
        while True:
            ready = self._odom.keys() & self._reference.keys()
            if not ready:
                self._wake = Future()
                await _Resumed(self._wake)
                continue
            await self._step(min(ready))

    def _state_matched(self) -> bool:
        """Whether each controller's reader of ``supervisor/state`` (its hidden node
        ``_<controller>_supervision``) is on the graph and every reader the graph shows has
        matched the state publisher: a controller counts its ``supervisor_timeout`` from step 0,
        and the publisher is new, so its first states must not go to a reader not yet matched
        (under load that match came more than a second after the start-up calls). Composed, the
        states go to the loop's controllers on the in-process bus, which needs no match."""
        if intra.bus_of(self.context) is not None:
            return True
        infos = self.get_subscriptions_info_by_topic(self.resolve_topic_name('supervisor/state'))
        names = {info.node_name for info in infos}
        return (all(f'_{c}_supervision' in names for c in self._change_state)
                and self._state_publisher.get_subscription_count() >= len(infos))

    async def _start_up(self) -> str | None:
        """The start-up sequence; the reason it failed, or None."""
        for controller in self._change_state:
            reason = await self._read_controller(controller)
            if reason is not None:
                return reason
        reason = await self._give_path()
        if reason is not None:
            return reason
        if self._generator_parameters is not None:
            reason = await self._read_trajectory()
            if reason is not None:
                return reason
        for controller, client in self._change_state.items():
            if not await self._wait_for_service(client):
                return self._absent(self._named(controller), client)
        for client in (self._hold, self._rate):
            if client is not None and not await self._wait_for_service(client):
                return self._absent('the trajectory generator', client)
        initial = self.automaton.modes[self.automaton.initial_mode].controller
        for controller in self._change_state:
            if controller != initial:
                reason = await self._set_enabled(controller, False)
                if reason is not None:
                    return reason
        return await self._set_enabled(initial, True)

    async def _read_controller(self, controller: str) -> str | None:
        """Read the controller's kind and its kind's parameters from its node and build its core
        (for V) from the controller registry."""
        client = self._get_parameters[controller]
        if not await self._wait_for_service(client):
            return self._absent(self._named(controller), client)
        got, reason = await self._get(client, controller, ['kind'])
        if reason is not None:
            return reason
        try:
            names = [p.name for p in controller_schema(got['kind'])]
        except ValueError as exc:
            return f'controller {controller!r}: {exc}'
        got, reason = await self._get(client, controller, names)
        if reason is not None:
            return reason
        try:
            values = controller_values({**self._shared, **got}, controller)
        except ConfigError as exc:
            return f'controller {controller!r}: {exc}'
        self._cores[controller] = make_controller(values)
        return None

    async def _give_path(self) -> str | None:
        """Hand /reference_path to the cores that follow it (``needs_path``), waiting for it up to
        ``service_timeout``; the reason it failed, or None (also when no core needs it)."""
        followers = [name for name, core in self._cores.items() if core.needs_path]
        if not followers:
            return None
        if not await self._wait_until(lambda: self._path is not None, self._timeout):
            return (f"no reference_path within {self._timeout:g} s (controller "
                    f"{', '.join(repr(f) for f in followers)} follows it)")
        try:
            points = decode_path(self._path).points
            for name in followers:
                self._cores[name].set_path(points)
        except (CodecError, ValueError) as exc:
            return f'reference_path refused: {exc}'
        return None

    async def _read_trajectory(self) -> str | None:
        """Read the trajectory's parameters from the generator and build its core, for the corner
        signals (the trajectory has one home: the generator's parameters)."""
        client = self._generator_parameters
        if not await self._wait_for_service(client):
            return self._absent('the trajectory generator', client)
        got, reason = await self._get(client, GENERATOR, [p.name for p in TRAJECTORY_SCHEMA],
                                      'trajectory generator')
        if reason is not None:
            return reason
        try:
            trajectory = make_trajectory(got)
        except (ConfigError, ValueError) as exc:
            return f'trajectory of {GENERATOR}: {exc}'
        self._corners = CornerSignals(trajectory, self._shared['limits.max_angular_accel'],
                                      self._scheme_corner_rate)  # type: ignore[arg-type]  # read: not None
        return None

    async def _get(self, client, controller: str, names: list[str], role: str = 'controller'):
        """The values of parameters ``names`` of node ``controller`` (by name; ``role`` names it
        in messages), and the reason it failed or None."""
        answer = await self._call(client, GetParameters.Request(names=names))
        if answer is None:
            return None, f'{role} {controller!r}: {self._no_answer(client)}'
        got = {name: parameter_value_to_python(value)
               for name, value in zip(names, answer.values)}
        missing = [name for name in names if got.get(name) is None]
        if missing:
            return None, f"{role} {controller!r} has no parameter {', '.join(missing)}"
        return got, None

    # --- one step --------------------------------------------------------------------------------
    async def _step(self, ns: int) -> None:
        self._graph_events.poll()  # a process gone, though this executor is behind
        odom = self._odom.pop(ns)
        reference = self._reference.pop(ns)
        self._last_ns = ns
        for pending in (self._odom, self._reference):  # older ones can no longer be matched
            for stale in [s for s in pending if s < ns]:
                del pending[stale]
        measurement = decode_odom(odom)
        assert self._signals is not None  # built at the start-up
        signals = self._signals.compute(measurement, decode_reference(reference), self._held,
                                        self._corner_rate)
        decision = self.supervisor.step(measurement.stamp, signals)
        if decision.transition is not None:
            self.transitions.append(decision.transition)
            self._log_transition(decision.transition)
            reason = await self._switch(ns, decision)
            if reason is not None:
                self._fault(reason)
            self._hand_over(ns, decision.next_mode)
        self._state_publisher.publish(self._state(ns, decision))

    def _hand_over(self, ns: int, mode: str) -> None:
        """Publish ``/supervisor/handover`` of step ``ns`` if the controller enabled for the next
        step is not the one the last hand-over named (docs/architecture.md, lockstep step 3)."""
        controller = self.enabled_controller or 'none'
        if controller != self._handed_to:
            self._handover_publisher.publish(
                encode_handover(ns, mode, controller))
            self._handed_to = controller

    async def _switch(self, ns: int, decision: Decision) -> str | None:
        """Carry out a transition decided at step ``ns``; the reason it failed, or None."""
        source = self.automaton.modes[decision.mode].controller
        target = self.automaton.modes[decision.next_mode].controller
        if not await self._command_arrived(ns):
            return (f'no /wheel_torque_cmd for stamp {decision.stamp!r} from {source} within '
                    f'{self._timeout:g} s')
        if source != target:
            reason = await self._set_enabled(source, False)
            if reason is not None:
                return reason
            reason = await self._set_enabled(target, True)
            if reason is not None:
                return reason
        for reset in decision.resets:
            if reset not in RESET_HOLD:
                reason = await self._set_corner_rate(reset)
                if reason is not None:
                    return reason
                continue
            hold = RESET_HOLD[reset]
            reason = await self._set(self._hold, SetBool.Request(data=hold),
                                     f'{reset}: hold({_flag(hold)})')
            if reason is not None:
                return reason
            self._held = hold
        return None

    async def _set_corner_rate(self, reset: str) -> str | None:
        """A rate reset: the generator's ``corner_rate`` parameter (0: full rate); the reason it
        failed, or None."""
        _, rate = parse_rate_reset(reset)
        value = 0.0 if rate is None else rate
        what = f'{reset}: {GENERATOR} corner_rate := {value:g}'
        client = self._rate
        assert client is not None  # a scheme with a rate reset has the client
        if not client.service_is_ready():
            return f'{what}: service {self._service(client)} is not available'
        request = SetParameters.Request(parameters=[Parameter(
            name='corner_rate', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                     double_value=value))])
        answer = await self._call(client, request)
        if answer is None:
            return f'{what}: {self._no_answer(client)}'
        result = answer.results[0]
        if not result.successful:
            return f'{what}: refused ({result.reason})'
        self._corner_rate = rate
        return None

    def _state(self, ns: int, decision: Decision) -> DiagnosticArray:
        """``supervisor/state`` for one step (docs/architecture.md)."""
        signals = decision.signals
        record = decision.transition
        return encode_supervisor_state(self._status(
            ns, decision.mode, decision.next_mode,
            lyapunov={mode: signals[f'V.{mode}'] for mode in self.automaton.modes},
            signals={name: value for name, value in signals.items() if not name.startswith('V.')},
            transition=None if record is None else record.as_dict()))

    def _status(self, ns: int, mode: str, next_mode: str, **content) -> SupervisorState:
        """The state of step ``ns``: the modes, their controller, the hold, the fault, and
        ``content`` (V, signals, transition)."""
        return SupervisorState(
            stamp_ns=ns, mode=mode, controller=self.automaton.modes[mode].controller,
            next_mode=next_mode, next_controller=self.enabled_controller or 'none',
            reference_held=self._held,
            fault=self.supervisor.fault_reason if self.supervisor.faulted else None, **content)

    def _publish_startup_fault(self) -> None:
        """The one state a supervisor that failed to start publishes before it exits: stamped with
        the newest odom seen (zero if none), the initial mode, no V or signal values."""
        mode = self.supervisor.mode
        msg = encode_supervisor_state(self._status(self._latest_ns, mode, mode))
        self._state_publisher.publish(msg)
        self._state_publisher.wait_for_all_acked(Duration(seconds=1.0))

    # --- faults and logs -------------------------------------------------------------------------
    def _fault(self, reason: str) -> None:
        if not self.supervisor.faulted:
            self.supervisor.fault(reason)
            self.get_logger().error(f'fault: {reason} -- no further switching')

    def _log_transition(self, record: TransitionRecord) -> None:
        previous = 'none' if record.v_prev_end is None else f'{record.v_prev_end:.6g}'
        self.get_logger().info(
            f't={record.stamp:.3f} s edge {record.edge}: {record.source} -> {record.target} '
            f'(V_end {record.v_end:.6g} vs V_prev_end {previous}, mlf {_flag(record.mlf_held)})')

    def exit_status(self) -> int:
        """0, or EXIT_FAULT if the supervisor entered the fault mode (at start-up or later) or
        stopped on an error."""
        return EXIT_FAULT if self.supervisor.faulted or self.crashed is not None else 0

    def destroy_node(self) -> None:
        """Destroy the node, then log the count of transitions (after the destruction, so that the
        line is printed even when a signal has already shut the context down)."""
        self._graph_events.destroy()
        super().destroy_node()
        text = f'{len(self.transitions)} transitions'
        if self.supervisor.faulted:
            self.get_logger().error(f'{text}; ended in fault: {self.supervisor.fault_reason}')
        else:
            self.get_logger().info(text)

    # --- waiting without blocking the executor ---------------------------------------------------
    async def _wait_for(self, future: Future, timeout: float) -> bool:
        """Await ``future`` for at most ``timeout`` s of wall time; whether it completed."""
        if future.done():
            return True
        wake = Future()

        def on_done(_=None):
            if not wake.done():
                wake.set_result(None)

        future.add_done_callback(on_done)
        self._deadlines[wake] = time.monotonic() + timeout
        try:
            await _Resumed(wake)
        finally:
            self._deadlines.pop(wake, None)
        return future.done()

    def _call_budget(self) -> float:
        """The wall time a call is given: ``service_timeout``, ``_STARTUP_CALLS`` times that before
        the first step (:meth:`_call`)."""
        return self._timeout * (1.0 if self._signals is not None else _STARTUP_CALLS)

    def _no_answer(self, client) -> str:
        """Why the last :meth:`_call` on ``client`` failed, with what the node saw of it."""
        offered = 'still offered' if client.service_is_ready() else 'no longer offered'
        return (f'no answer from {self._service(client)} within {self._call_budget():g} s '
                f'({self._requests_sent} requests sent; the service {offered})')

    async def _call(self, client, request):
        """``client``'s answer to ``request``, sent again every ``_RESEND`` s without one, for at
        most ``service_timeout`` s in all (``_STARTUP_CALLS`` times that at the start-up); None
        without an answer (every request is then withdrawn)."""
        deadline = time.monotonic() + self._call_budget()
        answered = Future()

        def on_answer(future: Future) -> None:
            if not answered.done():
                answered.set_result(future.result())

        futures: list[Future] = []
        try:
            while True:
                futures.append(client.call_async(request))
                futures[-1].add_done_callback(on_answer)
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    return None
                if await self._wait_for(answered, min(_RESEND, remaining)):
                    return answered.result()
                if time.monotonic() >= deadline:
                    return None
        finally:
            self._requests_sent = len(futures)
            for future in futures:
                if not future.done():
                    client.remove_pending_request(future)

    def _on_deadline_timer(self) -> None:
        """End the waits whose time is up; while stepping, look for the active controller's
        service (a controller gone without a bring-up to tell, as one started by hand)."""
        if self._signals is not None and not self.supervisor.faulted:
            active = self.automaton.modes[self.supervisor.mode].controller
            if active in self._change_state and not self._change_state[active].service_is_ready():
                self._fault(f'controller {active!r} is gone: service '
                            f'{self._service(self._change_state[active])} is no longer available')
        now = time.monotonic()
        for wake in [w for w, deadline in self._deadlines.items() if deadline <= now]:
            self._deadlines.pop(wake, None)
            if not wake.done():
                wake.set_result(None)

    async def _wait_until(self, condition, timeout: float) -> bool:
        """Await ``condition()`` becoming true, polled every 50 ms, for at most ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while not condition():
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return False
            await self._wait_for(Future(), min(_POLL, remaining))
        return True

    def _named(self, controller: str) -> str:
        """'controller 'x' (automaton.mode.<m>.controller)': the parameters that name it."""
        keys = ', '.join(f'automaton.mode.{m.name}.controller' for m in self.automaton.modes.values()
                         if m.controller == controller)
        return f'controller {controller!r} ({keys})'

    def _absent(self, who: str, client) -> str:
        return (f'{who} did not appear: no service {self._service(client)} within '
                f'{self._timeout:g} s')

    def _service(self, client) -> str:
        """The client's fully resolved service name, for messages."""
        return self.resolve_service_name(client.srv_name)

    async def _wait_for_service(self, client) -> bool:
        """Await ``client``'s service for at most ``service_timeout`` s; after a second without
        it, say once which service it waits for."""
        if await self._wait_until(client.service_is_ready, min(_WAITING_NOTICE, self._timeout)):
            return True
        self.get_logger().info(f'waiting for the service {self._service(client)} (up to '
                               f'{self._timeout:g} s)')
        return await self._wait_until(client.service_is_ready,
                                      max(0.0, self._timeout - _WAITING_NOTICE))

    async def _command_arrived(self, ns: int) -> bool:
        """Await the /wheel_torque_cmd of this step or a later one (it may have arrived already).
        In lockstep no later one exists before this step's state; in real time a controller that
        falls behind answers only the newest step it has, so this one may never come."""
        if any(stamp >= ns for stamp in self._commands):
            return True
        waiter = self._command_waiters[ns] = Future()
        try:
            return await self._wait_for(waiter, self._timeout)
        finally:
            self._command_waiters.pop(ns, None)

    async def _set_enabled(self, controller: str, value: bool) -> str | None:
        """``activate`` (``value``) or ``deactivate`` on ``controller`` (its lifecycle's
        ``change_state``), keeping :attr:`enabled_controller` (the controller active for the next
        step, which ``next_controller`` in the state names) up to date; the reason it failed, or
        None. After a failed call it is left as it was."""
        transition = Transition.TRANSITION_ACTIVATE if value else Transition.TRANSITION_DEACTIVATE
        reason = await self._set(self._change_state[controller],
                                 ChangeState.Request(transition=Transition(id=transition)),
                                 f'{"activate" if value else "deactivate"} on {controller}')
        if reason is None:
            if value:
                self.enabled_controller = controller
            elif self.enabled_controller == controller:
                self.enabled_controller = None
        return reason

    async def _set(self, client, request, what: str) -> str | None:
        """Send ``request`` (std_srvs/SetBool, lifecycle_msgs/ChangeState) and await its answer;
        the reason it failed, or None."""
        if not client.service_is_ready():
            return f'{what}: service {self._service(client)} is not available'
        response = await self._call(client, request)
        if response is None:
            return f'{what}: {self._no_answer(client)}'
        if not response.success:
            detail = response.message if isinstance(response, SetBool.Response) else \
                'its lifecycle state has no such transition, or the transition failed'
            return f'{what}: refused ({detail})'
        return None


def main(args=None) -> int:
    return run_node(lambda: SupervisorNode(exit_on_startup_failure=True), args,
                    after_spin=SupervisorNode.exit_status,
                    usage=lambda: node_usage(
                        'wmr_supervisor', 'supervisor', __doc__, SUPERVISOR_STATIC_SCHEMA,
                        'The automaton (automaton.*) comes from a scheme file config/supervisor_<NAME>.yaml '
                        '(scripts/run_supervisor.sh --scheme NAME; docs/architecture.md, "Schemes").'))
