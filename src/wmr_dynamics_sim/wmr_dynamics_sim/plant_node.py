"""The plant simulator node: owns simulation time, integrates the WMR model one control period per
step, publishes ``/clock``, ``/odom`` and ``/wheel_states`` (docs/architecture.md, "Time").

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
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from wmr_common.codec import (CodecError, clock_bytes, decode_torque_command, leading_stamp_ns,
                              odom_bytes, wheel_states_bytes)
from wmr_common.node_support import STEP_QOS, declare_schema, node_usage, run_node
from wmr_common.shared import SHARED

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

        self._clock_pub = self.create_publisher(ClockMsg, 'clock', STEP_QOS)
        self._odom_pub = self.create_publisher(Odometry, 'odom', STEP_QOS)
        self._wheel_pub = self.create_publisher(JointState, 'wheel_states', STEP_QOS)
        self._command_sub = self.create_subscription(JointState, 'wheel_torque_cmd',
                                                     self._on_command, STEP_QOS, raw=True)
        self._supervisor_sub = self.create_subscription(DiagnosticArray, 'supervisor/state',
                                                        self._on_supervisor_state, STEP_QOS, raw=True)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._watchdog = self.create_timer(WATCHDOG_PERIOD, self._on_watchdog, clock=self._steady)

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
        self._send('/clock', self._clock_pub, clock_bytes(ns))
        self._send('/odom', self._odom_pub, odom_bytes(ns, odom_fields(self._robot, s)))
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
            self._step_and_publish(*self._command)

    def _start_realtime(self):
        """Integrate the first step and pace the following ones on a wall timer."""
        tau = self._command if self._command is not None else (0.0, 0.0)
        self._last_valid_step = 0
        self._step_and_publish(*tau)
        period = self.config.period / self.config.realtime_factor
        self._rt_timer = self.create_timer(period, self._on_realtime_tick, clock=self._steady)

    def _on_realtime_tick(self):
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
        self._step_and_publish(*tau)

    def _on_watchdog(self):
        if self._rt_timer is not None:
            return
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
            return self._refuse(reason, f'stamp {ns * 1e-9:.9f} s')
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

    def _on_supervisor_state(self, data: bytes):
        if leading_stamp_ns(data) == self._pending_ns:
            self._supervisor_seen = True
            self._try_advance()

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

    def stepping_wall(self) -> float:
        """Wall time from the first advance to the latest (0 before the second step)."""
        return self._advance_walls[0] - self._advance_walls[1] if self.step > 1 else 0.0


ACK_TIMEOUT = 2.0  # s: how long the stopped plant waits for its last steps to be acknowledged


def _log_summary(node: PlantNode) -> int:
    """At the stop, before the publishers are destroyed: the last steps delivered, the summary."""
    node.wait_for_readers(ACK_TIMEOUT)
    print(f'[plant] {node.summary()}', file=sys.stderr, flush=True)
    return 0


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
    return run_node(PlantNode, args, after_spin=_log_summary,
                    usage=lambda: node_usage('wmr_dynamics_sim', 'plant', __doc__, PLANT_SCHEMA))


if __name__ == '__main__':
    sys.exit(main())
