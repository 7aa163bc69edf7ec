"""The plant simulator node: owns simulation time, integrates the WMR model one control period per
step, publishes ``/clock``, ``/odom`` and ``/wheel_states`` (docs/architecture.md, "Time"), and
once, at start-up, the robot's URDF built from its parameters (``config/robot.yaml``,
:func:`wmr_common.urdf.robot_urdf`) on ``/robot_description`` (std_msgs/String, reliable,
transient local, depth 1, as robot_state_publisher publishes it): the plant is in every graph, so
every bag holds it.

Lockstep (``realtime_factor: 0``): step k is published, then the plant advances once a valid
command and the supervisor state stamped t_k have both arrived. A 20 ms wall timer handles what
does not arrive: after ``lockstep_timeout`` without a valid command the step is integrated with
zero torque (counted, warned); after ``lockstep_timeout`` without the supervisor state the step
proceeds (counted, logged as an error).

Real time (``realtime_factor`` > 0): after the first step, a wall timer of T / realtime_factor
integrates each step with its command if it has arrived (else a deadline miss: with the newest
command that came late, answering an earlier step than the pending one but a later one than the
torque held, as a robot's drive applies the newest command it has; without one it holds the
previous torque); after ``command_timeout`` of simulated time without a valid command it applies
zero torque. It does not wait for the supervisor.

In both modes the first step (t = 0) waits for the graph: its timeout starts once
``/wheel_torque_cmd`` and ``/supervisor/state`` each have a publisher, so that slow start-up of the
other processes is not mistaken for a missing command.

A command is valid when it names exactly ``right_wheel_joint`` and ``left_wheel_joint`` (either
order), carries two finite efforts and is stamped t_k of the pending step. Anything else is never
integrated, only counted by reason and logged (at most once a second per reason).

Fail-safe (docs/faults.md, "Fail-safe"). The plant stops the robot -- zero torque -- when
``graph_events`` (the bring-up's latched report of the processes that exited) names a loop node,
or, in real time, when more than ``failsafe.max_consecutive_misses`` deadlines are missed in a row
(steps without a punctual command, and periods by which a tick of its timer came late: a starved
loop) or the state leaves the envelope (``failsafe.max_speed``, ``max_rate``, ``max_distance``, or
not finite). A controller gone: zero torque from the pending step on. The supervisor gone:
commands are applied up to its last state's stamp plus ``command_timeout``, zero torque from then
on. In lockstep the plant then no longer waits for the node gone: it paces itself at real time 1x
under the real-time rules. Once the robot is at rest (``scenario.rest_speed``,
``scenario.rest_rate``, as the monitor judges it) the plant waits for its readers to acknowledge
the last steps and ends the run as failed (:attr:`PlantNode.failure`, exit status 1) with one line
saying why.

Another graph on the same domain and namespace: no controller of this graph can answer a step
the plant has not published, so a command stamped in the plant's future, or a second publisher of
the clock topic (checked every ``GRAPH_CHECK_PERIOD``), means that another graph's nodes are mixed
with this one's. The plant then stops the run as failed (:attr:`PlantNode.failure`, exit status
1) with one line naming the domain and the namespace.
"""
from __future__ import annotations

import math
import os
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from wmr_common.codec import (CodecError, clock_bytes, decode_graph_events,
                              decode_torque_command, leading_stamp_ns, odom_bytes,
                              wheel_states_bytes)
from wmr_common.node_support import (GraphEvents, declare_schema, node_usage, publishers_not_heard,
                                     run_node, step_publisher, step_subscription)
from wmr_common.protocol import at_rest
from wmr_common.shared import SHARED
from wmr_common.urdf import robot_urdf

from .model import OMEGA_L, OMEGA_R, THETA_L, THETA_R, odom_fields
from .plant_config import PLANT_SCHEMA, PlantConfig

# Wall period of the timer that checks the lockstep timeouts [s].
WATCHDOG_PERIOD = 0.02
WAITING_NOTICE = 3.0   # s (wall) without its peers after which the plant says what it waits for
# Minimum wall time between two log lines about invalid commands of the same reason [s].
INVALID_LOG_INTERVAL = 1.0
# Reasons for refusing a command, in the order they are checked.
INVALID_REASONS = ('joints', 'effort', 'not_finite', 'stale_stamp', 'future_stamp')

TOPICS = ('/clock', '/odom', '/wheel_states')
# Wall time between two checks for a second publisher of the clock topic [s].
GRAPH_CHECK_PERIOD = 0.5
# Exit status of a plant that stopped its run (another graph on its domain and namespace).
EXIT_FAILED = 1
# recorder/progress: the newest only, delivered (a step held for it waits for this message).
RECORDER_PROGRESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                   reliability=ReliabilityPolicy.RELIABLE,
                                   durability=DurabilityPolicy.VOLATILE)
# /robot_description as robot_state_publisher offers it: a subscriber that comes later gets it.
ROBOT_DESCRIPTION_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                   reliability=ReliabilityPolicy.RELIABLE,
                                   durability=DurabilityPolicy.TRANSIENT_LOCAL)


class PlantNode(Node):
    """The ``plant`` node. Counters (read by tests and logged on shutdown): ``step`` (k of the
    pending step), ``publish_counts`` (per topic), ``command_timeouts``, ``invalid_commands`` (by
    reason), ``duplicate_commands``, ``deadline_misses``, ``late_commands`` (real time),
    ``supervisor_missing``."""

    def __init__(self, **kwargs):
        super().__init__('plant', **kwargs)
        values = declare_schema(self, PLANT_SCHEMA + SHARED)
        self.config = PlantConfig.from_values(values, self.get_name())
        self._integrator = self.config.integrator()
        self._robot = self.config.robot
        self._period_ns = round(self.config.period * 1e9)
        self._realtime = self.config.realtime_factor > 0.0
        self._timeout_steps = math.ceil(self.config.command_timeout / self.config.period - 1e-9)
        self._rest = (values['scenario.rest_speed'], values['scenario.rest_rate'])
        self._origin = (float(self.config.initial[0]), float(self.config.initial[1]))

        self.step = 0
        self.state = [float(v) for v in self.config.initial]
        self.publish_counts = dict.fromkeys(TOPICS, 0)
        self.command_timeouts = 0
        self._advance_walls = [0.0, 0.0]  # wall time of the latest and of the first advance
        self.invalid_commands = dict.fromkeys(INVALID_REASONS, 0)
        self.duplicate_commands = 0
        self.deadline_misses = 0
        self.late_commands = 0
        self.supervisor_missing = 0

        self._pending_ns = 0          # stamp of the pending step [ns]
        self._command = None          # (tau_r, tau_l) for the pending step, once a valid one arrived
        self._supervisor_seen = False  # the supervisor state of the pending step arrived
        self._wait_start = None       # wall time from which the pending step's timeout runs
        self._applied = (0.0, 0.0)    # torque applied over the period that ended at t_k
        self._last_valid_step = 0     # real time: last step that had a valid command
        self._late = None             # real time: (step, tau) of the newest command that came late
        self._invalid_logged = dict.fromkeys(INVALID_REASONS, -math.inf)
        self._rt_timer = None
        self._created = time.monotonic()
        self._waiting_said = False
        self._next_graph_check = self._created + GRAPH_CHECK_PERIOD
        self.failure: str | None = None  # why the plant stopped the run, if it did
        self.failsafe: str | None = None  # why the plant is stopping the robot, if it is
        self.failsafe_since_ns: int | None = None  # stamp of the step the fail-safe began at
        self._zero_from_ns: int | None = None  # fail-safe: zero torque for steps from this stamp
        self._last_supervisor_ns = -1  # newest supervisor state seen
        self._last_tick: float | None = None  # real time: wall time of the latest tick
        self._fields = None       # the /odom fields of the pending step's state
        self._gone: dict[str, str] = {}  # graph_events: node -> what happened to its process
        self._failsafe_lockstep = False  # the fail-safe began in lockstep (paced at 1x since)
        self._zero_wall: float | None = None  # wall time the fail-safe's zero torque began
        # Lockstep: the recorder's progress (the newest clock stamp it has taken) paces the steps
        # so that it never falls further behind than its history holds.
        lag = values['recorder_max_lag']
        self._recorder_lag_ns = lag * self._period_ns if lag > 0 and not self._realtime else None
        self._recorder_ns: int | None = None   # newest recorder/progress, once one arrived
        self._held_for_recorder = False         # the pending step waits for the recorder
        self.recorder_waits = 0                 # steps that waited for the recorder

        self._clock_pub = step_publisher(self, ClockMsg, 'clock')
        self._odom_pub = step_publisher(self, Odometry, 'odom')
        self._wheel_pub = step_publisher(self, JointState, 'wheel_states')
        self._description_pub = self.create_publisher(String, 'robot_description',
                                                      ROBOT_DESCRIPTION_QOS)
        self._description_pub.publish(String(data=robot_urdf(self._robot)))
        self._command_sub = step_subscription(self, JointState, 'wheel_torque_cmd', self._on_command)
        self._supervisor_sub = step_subscription(self, DiagnosticArray, 'supervisor/state',
                                                 self._on_supervisor_state)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._watchdog = self.create_timer(WATCHDOG_PERIOD, self._on_watchdog, clock=self._steady)
        # Published by the bring-up only when a process exits (a clock read a step, a take at
        # most every 20 ms: node_support.GraphEvents).
        self._graph_events = GraphEvents(self, self._on_graph_events)
        if self._recorder_lag_ns is not None:
            self.create_subscription(ClockMsg, 'recorder/progress', self._on_recorder_progress,
                                     RECORDER_PROGRESS_QOS, raw=True)

        mode = (f'real time x{self.config.realtime_factor:g} ({scheduling()})' if self._realtime
                else 'lockstep')
        self.get_logger().info(
            f'{mode}, T = {self.config.period:g} s ({self.config.substeps} RK4 substeps), '
            f'initial pose ({self.state[0]:g}, {self.state[1]:g}, {self.state[2]:g})')
        self._step_and_publish()

    # --- stepping -------------------------------------------------------------------------------
    def _publish_step(self):
        """Publish /clock, /odom and /wheel_states of step ``self.step`` and open it for input."""
        ns = self._pending_ns = self.step * self._period_ns
        self._command = None
        self._supervisor_seen = False
        self._wait_start = time.monotonic() if self.step > 0 else None
        s = self.state
        self._fields = odom_fields(self._robot, s)
        self._send('/clock', self._clock_pub, clock_bytes(ns))
        self._send('/odom', self._odom_pub, odom_bytes(ns, self._fields))
        self._send('/wheel_states', self._wheel_pub, wheel_states_bytes(
            ns, (s[THETA_R], s[THETA_L]), (s[OMEGA_R], s[OMEGA_L]), self._applied))

    def _send(self, topic: str, publisher, msg: bytes):
        """Publish ``msg`` (serialised by the codec) and count it (an exception, as at shutdown,
        leaves the count alone)."""
        publisher.publish(msg)
        self.publish_counts[topic] += 1

    def _step_and_publish(self, *tau):
        """Integrate under ``tau`` (if given) and publish the step. A stop request (SIGINT,
        SIGTERM) is only seen between two callbacks (``node_support.StopRequest``), never in here."""
        if tau:
            self.state = self._integrator.step(self.state, *tau).tolist()
            self._applied = tau
            self.step += 1
            self._advance_walls[self.step == 1] = time.monotonic()
        self._publish_step()

    def _try_advance(self):
        """Lockstep (and the first step in real time): advance once the step's inputs are in."""
        if self._command is None:
            return
        if self._realtime:
            if self.step == 0:
                self._start_realtime()
            return
        if self._supervisor_seen:
            if self._recorder_behind():
                if not self._held_for_recorder:
                    self._held_for_recorder = True
                    self.recorder_waits += 1
                return
            self._step_and_publish(*self._command)

    def _recorder_behind(self) -> bool:
        """Lockstep: the recorder has taken no clock within ``recorder_max_lag`` steps of the
        pending one (never before its first progress message, nor once it has been waited for
        ``lockstep_timeout`` in vain)."""
        recorded = self._recorder_ns
        return (recorded is not None and self._recorder_lag_ns is not None
                and self._pending_ns - recorded > self._recorder_lag_ns)

    def _on_recorder_progress(self, data: bytes):
        ns = leading_stamp_ns(data)
        if self._recorder_ns is None or ns > self._recorder_ns:
            self._recorder_ns = ns
        if self._held_for_recorder and not self._recorder_behind():
            self._held_for_recorder = False
            self._try_advance()

    def _start_realtime(self):
        """Integrate the first step and pace the following ones on a wall timer."""
        tau = self._command if self._command is not None else (0.0, 0.0)
        self._last_valid_step = 0
        self._step_and_publish(*tau)
        self._pace(self.config.realtime_factor)

    def _pace(self, factor: float):
        """Step on a wall timer of T / ``factor`` from now on."""
        self._realtime_period = self.config.period / factor
        self._last_tick = time.monotonic()
        self._rt_timer = self.create_timer(self._realtime_period, self._on_realtime_tick,
                                           clock=self._steady)

    def _on_realtime_tick(self):
        self._graph_events.poll()
        now = time.monotonic()
        # periods by which this tick came late: steps the loop did not take in time
        behind = int((now - self._last_tick) / self._realtime_period) - 1
        self._last_tick = now
        if self._command is not None:
            tau = self._command
            self._last_valid_step = self.step
        else:
            self.deadline_misses += 1
            if self._late is not None:
                # the newest command, though it answers an earlier step: newer than the one held
                # (_on_command keeps only such)
                self._last_valid_step, tau = self._late
            elif self.step - self._last_valid_step >= self._timeout_steps:
                tau = (0.0, 0.0)
            else:
                tau = self._applied
        self._late = None
        if self.failsafe is None:
            self._check_loop(behind)
        if self.failsafe is not None and self._pending_ns >= self._zero_from_ns:
            tau = (0.0, 0.0)
        self._step_and_publish(*tau)
        if self.failsafe is not None and self.failure is None:
            self._stop_when_at_rest()

    def _check_loop(self, behind: int):
        """Real time: the deadlines missed in a row and the envelope (a few comparisons).

        Missed in a row: the steps since the one the torque applied answers (a late command that
        answers the step before keeps it at 1), or the periods by which this tick came late (a
        starved loop takes no step at all while it is starved; a loop that is only slow, each
        tick a little late, dilates simulated time and is not counted)."""
        config = self.config
        age = self.step - self._last_valid_step
        limit = config.max_consecutive_misses
        x, y, _, _, _, _, v, omega = self._fields
        reason = None
        if limit and max(age, behind) > limit:
            reason = (f'{max(age, behind)} deadlines missed in a row (more than '
                      f'failsafe.max_consecutive_misses = {limit}: '
                      + (f'the loop stood still for {behind} periods' if behind > age else
                         'no command since the one for t = '
                         f'{self._last_valid_step * self.config.period:.3f} s') + ')')
        elif not (abs(v) <= config.max_speed):  # also NaN
            reason = f'|v| = {abs(v):.3g} m/s beyond failsafe.max_speed = {config.max_speed:g} m/s'
        elif not (abs(omega) <= config.max_rate):
            reason = (f'|omega| = {abs(omega):.3g} rad/s beyond failsafe.max_rate = '
                      f'{config.max_rate:g} rad/s')
        elif not (math.hypot(x - self._origin[0], y - self._origin[1]) <= config.max_distance):
            reason = (f'P_o at ({x:.3g}, {y:.3g}) m, beyond failsafe.max_distance = '
                      f'{config.max_distance:g} m of its initial position')
        if reason is not None:
            self._enter_failsafe(reason, self._pending_ns)

    def _enter_failsafe(self, reason: str, zero_from_ns: int):
        """Stop the robot: zero torque for the steps from ``zero_from_ns`` on; in lockstep, stop
        waiting and pace the steps at real time 1x."""
        if self.failsafe is not None:
            self._zero_from_ns = min(self._zero_from_ns, max(zero_from_ns, self._pending_ns))
            return
        self.failsafe = reason
        self.failsafe_since_ns = self._pending_ns
        zero = self._zero_from_ns = max(zero_from_ns, self._pending_ns)
        self.get_logger().error(
            f'fail-safe at t = {self._pending_ns * 1e-9:.3f} s: {reason}; zero torque from '
            f't = {zero * 1e-9:.3f} s until the robot is at rest')
        if self._rt_timer is None and self.step > 0:  # lockstep: wait no more
            self._failsafe_lockstep = True
            self._realtime = True
            self._last_valid_step = self.step - 1
            self._pace(1.0)

    def _stop_when_at_rest(self):
        """Fail-safe: once the zero torque is on and the robot is at rest, end the run as failed
        (after the readers have acknowledged the last steps)."""
        _, _, _, _, _, _, v, omega = self._fields
        finite = math.isfinite(v) and math.isfinite(omega)
        if finite and self._pending_ns <= self._zero_from_ns:
            return
        now = time.monotonic()
        if self._zero_wall is None:
            self._zero_wall = now
        rest = at_rest(v, omega, *self._rest)
        coasted = self._failsafe_lockstep and now - self._zero_wall > LOCKSTEP_COAST
        if finite and not rest and not coasted:
            return
        t = self._pending_ns * 1e-9
        where = ('at rest' if rest else 'coasting (lockstep: the rest of the coast under friction '
                 f'is not simulated, {LOCKSTEP_COAST:g} s of wall time after the zero torque began)'
                 if finite else 'the state not finite')
        self.failure = (f'fail-safe: {self.failsafe}; zero torque from t = '
                        f'{self._zero_from_ns * 1e-9:.3f} s, {where} at t = {t:.3f} s '
                        f'(|v| {abs(v):.2g} m/s, |omega| {abs(omega):.2g} rad/s): stopping the run '
                        'as failed')
        self.get_logger().error(self.failure)
        self._rt_timer.cancel()
        # a reader of a node gone (its participant not yet dropped: the DDS lease) never
        # acknowledges, so the wait is short then; else as at any stop (the recorder, starved
        # under load, can take a second)
        gone = ' gone (' in self.failsafe
        self.wait_for_readers(FAILSAFE_ACK_TIMEOUT if gone else ACK_TIMEOUT)
        self.context.try_shutdown()

    def _on_watchdog(self):
        now = time.monotonic()
        if now >= self._next_graph_check:
            self._next_graph_check = now + GRAPH_CHECK_PERIOD
            clocks = self.count_publishers(self._clock_pub.topic_name)
            if clocks > 1:
                return self._fail(f'{clocks} publishers of {self._clock_pub.topic_name}')
            for sub in (self._command_sub, self._supervisor_sub):
                outside = publishers_not_heard(sub)
                if outside > 0:
                    return self._fail(f'{outside} publishers of {sub.topic_name} outside the loop')
        if self._rt_timer is not None:
            return None
        if self._wait_start is None:  # the first step: wait for the graph to be there
            missing = [what for what, sub in (
                ('a controller (wheel_torque_cmd)', self._command_sub),
                ('the supervisor (supervisor/state)', self._supervisor_sub))
                if sub.get_publisher_count() == 0]
            if not missing:
                self._wait_start = time.monotonic()
            elif not self._waiting_said and time.monotonic() - self._created > WAITING_NOTICE:
                self._waiting_said = True  # said once
                self.get_logger().info(f'waiting for {" and ".join(missing)} before the first '
                                       'step (t = 0 is published; no time passes until then)')
            return
        if time.monotonic() - self._wait_start < self.config.lockstep_timeout:
            return
        t = self._pending_ns * 1e-9
        if self._realtime:  # the first step in real time: no command arrived
            self.command_timeouts += 1
            self.get_logger().warn(f'no valid /wheel_torque_cmd for t = {t:.3f} s within '
                                   f'{self.config.lockstep_timeout:g} s: zero torque')
            self._start_realtime()
            return
        tau = self._command
        if tau is None:
            self.command_timeouts += 1
            tau = (0.0, 0.0)
            self.get_logger().warn(
                f'no valid /wheel_torque_cmd for t = {t:.3f} s within '
                f'{self.config.lockstep_timeout:g} s: zero torque for this step '
                f'({self.command_timeouts} so far)')
        if self._held_for_recorder:  # the recorder took nothing for lockstep_timeout: stuck
            self._held_for_recorder = False
            self.get_logger().warn(
                f'the recorder has taken no step since t = {self._recorder_ns * 1e-9:.3f} s '
                f'(recorder/progress) for {self.config.lockstep_timeout:g} s: stepping on without '
                'waiting for it until it takes steps again (what it misses is counted in the bag)')
            self._recorder_ns = None  # until its next progress message
        if not self._supervisor_seen:
            self.supervisor_missing += 1
            self.get_logger().error(
                f'no /supervisor/state for t = {t:.3f} s within {self.config.lockstep_timeout:g} '
                f's: proceeding without it ({self.supervisor_missing} so far)')
        self._step_and_publish(*tau)

    # --- inputs ---------------------------------------------------------------------------------
    def _on_command(self, data: bytes):
        try:
            ns, tau_r, tau_l = decode_torque_command(data)
        except CodecError as exc:
            return self._refuse(exc.reason, exc.detail)
        if ns != self._pending_ns:
            step = ns // self._period_ns
            if (self._realtime and ns < self._pending_ns and ns % self._period_ns == 0
                    and step > self._last_valid_step
                    and (self._late is None or step > self._late[0])):
                # real time: it missed its deadline, but is newer than the torque held
                self.late_commands += 1
                self._late = (step, (tau_r, tau_l))
                return None
            reason = 'stale_stamp' if ns < self._pending_ns else 'future_stamp'
            self._refuse(reason, f'stamp {ns * 1e-9:.9f} s')
            if reason == 'future_stamp':
                self._fail(f'a /wheel_torque_cmd stamped {ns * 1e-9:.9f} s, in the future of '
                           f'the pending step t = {self._pending_ns * 1e-9:.3f} s')
            return None
        if self._command is not None:
            self.duplicate_commands += 1
            return None
        self._command = (tau_r, tau_l)
        self._try_advance()
        return None

    def _refuse(self, reason: str, detail: str):
        self.invalid_commands[reason] += 1
        now = time.monotonic()
        if now - self._invalid_logged[reason] >= INVALID_LOG_INTERVAL:
            self._invalid_logged[reason] = now
            self.get_logger().warn(
                f'invalid /wheel_torque_cmd ({reason}: {detail}) while at t = '
                f'{self._pending_ns * 1e-9:.3f} s: not integrated '
                f'({self.invalid_commands[reason]} of this kind so far)')

    def _fail(self, what: str) -> None:
        """Stop the run as failed: another graph's nodes are on this domain and namespace."""
        if self.failure is not None:
            return
        namespace = self.get_namespace()
        self.failure = (f'another graph runs on ROS_DOMAIN_ID {self.context.get_domain_id()} in '
                        f'namespace {namespace} ({what}): stopping this run as failed; give each '
                        'graph its own namespace (--namespace) or ROS_DOMAIN_ID')
        self.get_logger().error(self.failure)
        self.context.try_shutdown()

    def _on_supervisor_state(self, data: bytes):
        ns = leading_stamp_ns(data)
        if ns > self._last_supervisor_ns:
            self._last_supervisor_ns = ns
        if ns == self._pending_ns:
            self._supervisor_seen = True
            self._try_advance()

    def _on_graph_events(self, msg: DiagnosticArray):
        """A process exited (the bring-up's report): a loop node gone stops the robot."""
        for gone in decode_graph_events(msg):
            name, what, loop = gone.node, gone.what, gone.loop
            if name in self._gone or name == self.get_name():
                continue
            self._gone[name] = what
            self.get_logger().warn(f'graph_events: {name} gone ({what}) at t = '
                                   f'{self._pending_ns * 1e-9:.3f} s')
            if not loop:
                continue
            reason = f'{name} gone ({what})'
            if name == 'supervisor':
                zero = self._last_supervisor_ns + self._timeout_steps * self._period_ns
            else:
                zero = self._pending_ns
            earlier = self.failsafe
            self._enter_failsafe(reason, zero)
            if earlier is not None and ' gone (' not in earlier:
                self.failsafe = f'{reason}, after {earlier}'  # the cause before its symptoms

    # --- shutdown -------------------------------------------------------------------------------
    def wait_for_readers(self, timeout: float) -> bool:
        """Wait, at most ``timeout`` s, until every matched reader (the recorder's above all) has
        acknowledged every step published, so that the last steps reach the bag; warn if not."""
        deadline = time.monotonic() + timeout
        for publisher in (self._clock_pub, self._odom_pub, self._wheel_pub):
            left = deadline - time.monotonic()
            if left <= 0 or not publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                self.get_logger().warn(f"'{publisher.topic_name}': not every reader acknowledged "
                                       f'the last steps within {timeout:g} s of the stop')
                return False
        return True

    def summary(self) -> str:
        """One line: what the plant did over the run."""
        counts = ', '.join(f'{topic} {n}' for topic, n in self.publish_counts.items())
        invalid = sum(self.invalid_commands.values())
        by_reason = ', '.join(f'{r} {n}' for r, n in self.invalid_commands.items() if n)
        return (f'summary: {self.step} steps, sim time {self._pending_ns * 1e-9:.3f} s; '
                f'published {counts}; command timeouts {self.command_timeouts}; '
                f'invalid commands {invalid}' + (f' ({by_reason})' if by_reason else '') +
                f'; duplicates {self.duplicate_commands}; deadline misses {self.deadline_misses}'
                f'; supervisor-missing steps {self.supervisor_missing}; '
                f'late commands {self.late_commands}; '
                f'stepping wall {self.stepping_wall():.3f} s')

    def report(self) -> dict:
        """What the plant did over the run, as numbers (the bring-up's run.json)."""
        return {'steps': self.step, 'sim_time_s': self._pending_ns * 1e-9,
                'published': {self.resolve_topic_name(t.lstrip('/')): n
                              for t, n in self.publish_counts.items()},
                'command_timeouts': self.command_timeouts,
                'invalid_commands': dict(self.invalid_commands),
                'duplicate_commands': self.duplicate_commands,
                'deadline_misses': self.deadline_misses, 'late_commands': self.late_commands,
                'supervisor_missing': self.supervisor_missing, 'recorder_waits': self.recorder_waits,
                'failsafe': self.failsafe,
                'failsafe_since_s': None if self.failsafe_since_ns is None
                else self.failsafe_since_ns * 1e-9,
                'stepping_wall_s': self.stepping_wall(), 'realtime_factor':
                self.config.realtime_factor, 'scheduling': scheduling(), 'failure': self.failure}

    def destroy_node(self):
        self._graph_events.destroy()
        super().destroy_node()

    def stepping_wall(self) -> float:
        """Wall time from the first advance to the latest (0 before the second step)."""
        return self._advance_walls[0] - self._advance_walls[1] if self.step > 1 else 0.0


ACK_TIMEOUT = 2.0  # s: how long the stopped plant waits for its last steps to be acknowledged
# s (wall): a fail-safe begun in lockstep ends the run this long after its zero torque began, at
# rest or not: simulated time does not matter to a robot there, and the coast that follows is the
# plant's free motion under friction (from 0.5 m/s, about 4 s simulated, 20 s of wall time here)
LOCKSTEP_COAST = 1.0
FAILSAFE_ACK_TIMEOUT = 0.5  # s: the same at the end of a fail-safe for a node gone (a dead reader)


def log_summary(node: PlantNode) -> int:
    """At the stop, before the publishers are destroyed: the last steps delivered, the summary."""
    if node.context.ok():  # not after the plant stopped the run itself
        node.wait_for_readers(ACK_TIMEOUT)
    print(f'[plant] {node.summary()}', file=sys.stderr, flush=True)
    return EXIT_FAILED if node.failure else 0


def scheduling() -> str:
    """This process's scheduling policy and priority as the kernel has them (``SCHED_FIFO 50``;
    ``chrt -f 50 ros2 run ...`` or ``run_scenario.sh --realtime-priority 50`` sets it)."""
    policy = os.sched_getscheduler(0)
    names = {os.SCHED_OTHER: 'SCHED_OTHER', os.SCHED_FIFO: 'SCHED_FIFO', os.SCHED_RR: 'SCHED_RR',
             os.SCHED_BATCH: 'SCHED_BATCH', os.SCHED_IDLE: 'SCHED_IDLE'}
    name = names.get(policy, f'policy {policy}')
    if policy in (os.SCHED_FIFO, os.SCHED_RR):
        return f'{name} {os.sched_getparam(0).sched_priority}'
    return name


def main(args=None):
    return run_node(PlantNode, args, after_spin=log_summary,
                    usage=lambda: node_usage('wmr_dynamics_sim', 'plant', __doc__, PLANT_SCHEMA))


if __name__ == '__main__':
    sys.exit(main())
