"""The scenario monitor: watches a running graph, prints its progress, and ends with an exit status
that says how the run ended (scripts/run_scenario.sh waits for it).

It reads the goal and the trajectory's duration from ``/reference_path`` (the last pose and its
stamp), the time, the mode, the switches and faults from ``/supervisor/state``, the time held from
the ``hold``/``release`` events, and, from the ``end`` event on, the progress from ``/reference``
(``time_from_start``) and P_c from ``/odom`` (P_o + d (cos yaw, sin yaw)).

It subscribes to ``/odom`` and ``/reference`` (volatile: no history) ``WATCH_LEAD`` of simulated
time before the end can come (the progress is at most t - time held), so that each step from the
``end`` on reaches it as it is published. If either subscription's first message came after the
``end`` step (subscribed too late to have seen it), it subscribes again with the history
(transient local), as it does when the ``end`` event comes first. Subscribing with the history at
the end made two writers send their last 1000 messages each at once; in real time at 500 steps per
wall second, 14-31 deadlines around the end event were missed.

Exit status (``EXIT_*`` below; 2 is a refused configuration, as for every node):

* 0 -- complete: the robot is at rest at the goal -- the reference has finished (progress >=
  duration), P_c is within ``scenario.goal_tolerance`` of the goal and |v| < ``scenario.rest_speed``,
  |omega| < ``scenario.rest_rate`` at the same step (``wmr_common.protocol.run_complete``); a robot
  that drives through the goal is not complete until it has come back to rest within the tolerance;
* 1 -- the supervisor published level ERROR (its fault is printed);
* 3 -- not settled: the simulated time exceeded duration + time held + ``scenario.settle_time``
  without completion (at rest at the goal), or one hold of the reference lasted longer than
  ``scenario.settle_time`` (a turn that does not finish; the same two conditions as the offline runner,
  ``wmr_common.protocol.run_failed``);
* 4 -- stalled: ``wall_timeout`` seconds of wall time passed without a new step (the graph
  stopped stepping or never started);
* 5 -- stopped by a signal before a verdict.

After a verdict it prints one ``[monitor]`` line, shuts its context down and exits by itself.
"""
from __future__ import annotations

import collections
import functools
import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import MultiDOFJointTrajectory

from wmr_common.codec import (CodecError, decode_events, decode_odom, decode_path,
                              leading_stamp_ns, reference_progress_ns, stamp_ns,
                              supervisor_status)
from wmr_common.conventions import format_duration
from wmr_common.node_support import LATCHED_QOS, STEP_QOS, declare_schema, node_usage, run_node
from wmr_common.protocol import goal_reached, reference_finished, run_complete, run_failed
from wmr_common.params import DOUBLE, STRING, Param
from wmr_common.shared import SHARED, RobotParams, ScenarioParams

EXIT_COMPLETE = 0
EXIT_FAULT = 1
EXIT_NOT_SETTLED = 3
EXIT_WALL_TIMEOUT = 4
EXIT_INTERRUPTED = 5

NS = 1_000_000_000
ERROR_LEVEL = DiagnosticStatus.ERROR[0]
# Unmatched /odom and /reference messages kept before the older ones are dropped.
MAX_PENDING = 4000
# Simulated time before the end can come at which /odom and /reference are subscribed [s].
WATCH_LEAD = 0.5  # (from then on the monitor takes /odom and /reference every step)
# /odom and /reference from the moment of subscription on (no history)
_WATCH_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STEP_QOS.depth,
                        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

MONITOR_SCHEMA = (
    Param('wall_timeout', DOUBLE, 600.0, 'wall time without a new simulation step after which '
          'the run is declared stalled (exit status 4)', 's', low=0.0, low_open=True),
    Param('progress_period', DOUBLE, 5.0, 'wall time between two progress lines in the log style',
          's', low=0.0, low_open=True),
    Param('progress_style', STRING, 'auto', 'line: one progress line rewritten in place (a '
          'terminal); log: a line every progress_period; auto: line if stdout is a terminal',
          choices=('auto', 'line', 'log')),
)
LINE_REFRESH = 0.5  # s (wall) between two updates of the progress line in the line style

_in_place = False  # the progress line is on the terminal, without its newline


def _say(text: str):
    global _in_place
    print(('\n' if _in_place else '') + f'[monitor] {text}', flush=True)
    _in_place = False


def _say_in_place(text: str):
    """Rewrite the terminal's current line with ``text`` (clearing what was longer)."""
    global _in_place
    print(f'\r\033[K[monitor] {text}', end='', flush=True)
    _in_place = True




def time_left(t: float, end: float, settle_time: float, factor: float) -> str:
    """The progress line's estimate at simulated time ``t`` [s] of a reference that ends at
    ``end`` (its duration plus the time held so far), stepping ``factor`` times real time: the
    wall time until the reference ends; after that, the run goes on only until the robot is at
    rest at the goal, which takes at most what is left of ``settle_time``."""
    if t < end:
        return f'about {format_duration((end - t) / factor)} left'
    settle_left = max(0.0, end + settle_time - t) / factor
    return f'the reference at its end, settling (at most {format_duration(settle_left)} left)'


class ScenarioMonitorNode(Node):
    """The ``scenario_monitor`` node. ``verdict`` is None while the run goes on, then one of the
    ``EXIT_*`` codes. With ``exit_on_verdict`` (the default) the node shuts its context down once
    it has a verdict; in-process tests pass False and read ``verdict``.

    Until the ``end`` event it reads only ``/supervisor/state`` per step (time, mode, switches,
    faults) and the events (time held); from the ``end`` event on it also subscribes to ``/odom``
    and ``/reference``, whose history (step QoS) still holds the steps since the end, and judges
    every step by its ``/odom`` and ``/reference`` of the same stamp."""

    def __init__(self, exit_on_verdict: bool = True, **kwargs):
        super().__init__('scenario_monitor', **kwargs)
        values = declare_schema(self, SHARED + MONITOR_SCHEMA)
        self._d = RobotParams.from_values(values).d
        self._scenario = ScenarioParams.from_values(values)
        self._wall_timeout = values['wall_timeout']
        self._exit_on_verdict = exit_on_verdict

        self.verdict: int | None = None
        self.verdict_text: str | None = None  # the verdict's line
        self.duration: float | None = None  # of the trajectory [s], from /reference_path
        self.goal: tuple[float, float] | None = None  # (x, y) [m]
        self.t = 0.0                  # latest simulation time seen [s]
        self._latest = -1.0
        self.progress: float | None = None  # progress of the latest /reference [s] (after the end)
        self.mode = None              # the active mode, once the supervisor's state has come
        self.switches = 0
        self.events: list[str] = []   # names of the /reference_events statuses, in order
        self._held_ns = 0             # time held in closed hold intervals [ns]
        self._hold_start_ns: int | None = None  # stamp of the current hold [ns], None while running
        self._ref_ns = -1             # stamp of the latest step judged [ns]
        self._pending_odom: dict = {}  # stamp [ns] -> (P_c, v, omega) of an /odom without its /reference
        self._pending_reference: dict = {}  # stamp [ns] -> progress of a /reference without its /odom
        self._started = False
        self._watching = False        # /odom and /reference subscribed
        self._durable = False         # ... with their history (transient local)
        self._end_ns: int | None = None  # stamp of the end event [ns]
        self._first_ns: dict = {}     # topic -> stamp of its first message, volatile subscription
        self._covered = False         # every step from the end on is coming: judge them
        self._unjudged: collections.deque = collections.deque(maxlen=MAX_PENDING)  # (ns, progress, odom) until then
        self.reached_at: float | None = None  # stamp of the first step at the goal, moving or not [s]

        self.create_subscription(Path, 'reference_path', self._on_path, LATCHED_QOS)
        self.create_subscription(DiagnosticArray, 'reference_events', self._on_events, LATCHED_QOS)
        self.create_subscription(DiagnosticArray, 'supervisor/state', self._on_supervisor, STEP_QOS,
                                 raw=True)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        style = values['progress_style']
        self._in_place = style == 'line' or (style == 'auto' and sys.stdout.isatty())
        self.create_timer(LINE_REFRESH if self._in_place else values['progress_period'],
                          self._on_progress_timer, clock=steady)
        self._waiting_said = False
        self._wall_start = time.monotonic()
        self._first_step: tuple[float, float] | None = None  # (wall time, t) of the first step seen
        self._last_step_wall = time.monotonic()  # wall time at which t last advanced
        self.create_timer(min(1.0, 0.5 * self._wall_timeout), self._on_stall_timer, clock=steady)

    @property
    def held(self) -> float:
        """Time the reference has been held so far [s]."""
        if self.progress is not None:
            return max(0.0, self._ref_ns * 1e-9 - self.progress)
        held = self._held_ns
        if self._hold_start_ns is not None:
            held += max(0, round(self.t * NS) - self._hold_start_ns)
        return held * 1e-9

    @property
    def finished(self) -> bool:
        return (self.duration is not None and self.progress is not None
                and bool(reference_finished(self.progress, self.duration)))

    @property
    def current_hold(self) -> float:
        """Length of the current hold of the reference [s] (0 while it runs)."""
        if self._hold_start_ns is None:
            return 0.0
        return max(0, round(self.t * NS) - self._hold_start_ns) * 1e-9

    # --- inputs ---------------------------------------------------------------------------------
    def _on_path(self, msg: Path):
        try:
            path = decode_path(msg)
        except CodecError:
            return
        self.duration, self.goal = path.duration, path.goal

    def _on_events(self, msg: DiagnosticArray):
        ns = stamp_ns(msg.header.stamp)
        for kind, _ in decode_events(msg):
            self.events.append(kind)
            if kind == 'hold' and self._hold_start_ns is None:
                self._hold_start_ns = ns
            elif kind == 'release' and self._hold_start_ns is not None:
                self._held_ns += ns - self._hold_start_ns
                self._hold_start_ns = None
            elif kind == 'end' and self._end_ns is None:
                self._end_ns = ns
                if not self._watching:
                    self._watch(durable=True)
                self._check_coverage()

    def _watch(self, durable: bool):
        """Subscribe to /odom and /reference: with their history (``durable``) or from now on."""
        self._watching, self._durable = True, durable
        qos = STEP_QOS if durable else _WATCH_QOS
        self.create_subscription(MultiDOFJointTrajectory, 'reference',
                                 functools.partial(self._on_reference, durable=durable), qos,
                                 raw=True)
        self.create_subscription(Odometry, 'odom', functools.partial(self._on_odom, durable=durable),
                                 qos, raw=True)

    def _check_coverage(self):
        """Once the end has come: judge if every step from it on is coming (subscribed with the
        history, or both volatile subscriptions began at or before the end step); subscribe with
        the history if one began after it."""
        if self._covered or self._end_ns is None:
            return
        if self._durable:
            self._covered = True
            return
        if len(self._first_ns) < 2:
            return  # a first message still to come
        self._covered = True
        if max(self._first_ns.values()) <= self._end_ns:
            for step in [u for u in self._unjudged if u[0] >= self._end_ns]:
                self._judge(*step)  # the steps from the end on that came before the end event
        else:
            self._pending_odom.clear()
            self._pending_reference.clear()
            self._watch(durable=True)  # the volatile ones' messages are ignored from now on
        self._unjudged.clear()

    def _of_current_watch(self, topic: str, ns: int, durable: bool) -> bool:
        """Whether a message of ``topic`` stamped ``ns`` is for judging (not from a volatile
        subscription since replaced); notes the first of each volatile one."""
        if durable != self._durable:
            return False
        if not durable and topic not in self._first_ns:
            self._first_ns[topic] = ns
            self._check_coverage()
        return True

    def _on_supervisor(self, msg: DiagnosticArray):
        found = supervisor_status(msg)
        if found is None:
            return
        ns, level, message, pairs = found
        t = ns * 1e-9
        self._advance_time(t)
        self._announce()
        for key, value in pairs:
            if key == 'mode':
                self.mode = value
            elif key == 'transition.edge':
                self.switches += 1
        if level >= ERROR_LEVEL:
            self._decide(EXIT_FAULT, f'supervisor fault at t={t:.9g} s: {message}')
        self._check_hold(t)
        if (not self._watching and self.duration is not None
                and t - self.held >= self.duration - WATCH_LEAD):
            self._watch(durable=False)

    def _check_hold(self, t: float):
        """A hold longer than the settle time ends the run: the reference is frozen, so the
        end-of-run condition alone would never come."""
        if self.verdict is not None or self._hold_start_ns is None or self.duration is None:
            return
        start = self._hold_start_ns * 1e-9
        if run_failed(t, self.duration, self.held, t - start, self._scenario.settle_time):
            self._decide(EXIT_NOT_SETTLED, f'not settled: the reference has been held since '
                         f't={start:.9g} s, {t - start:.3f} s at t={t:.9g} s, longer than the '
                         f'settle time {self._scenario.settle_time:g} s (the turn does not finish)')

    def _on_reference(self, data: bytes, durable: bool = True):
        try:
            progress = reference_progress_ns(data) * 1e-9
        except CodecError:
            return
        ns = leading_stamp_ns(data)
        if not self._of_current_watch('reference', ns, durable):
            return
        odom = self._pending_odom.pop(ns, None)
        if odom is None:
            self._pending_reference[ns] = progress
        else:
            self._judge(ns, progress, odom)

    def _on_odom(self, data: bytes, durable: bool = True):
        ns = leading_stamp_ns(data)
        if not self._of_current_watch('odom', ns, durable):
            return
        self._advance_time(ns * 1e-9)
        m = decode_odom(data)
        odom = (m.centre_of_mass(self._d), m.v, m.omega)
        progress = self._pending_reference.pop(ns, None)
        if progress is None:
            self._pending_odom[ns] = odom
        else:
            self._judge(ns, progress, odom)

    def _advance_time(self, t: float):
        if self._first_step is None:
            self._first_step = (time.monotonic(), t)
        if t > self._latest:
            self._latest = t
            self._last_step_wall = time.monotonic()
            self.t = t

    def _announce(self):
        if not self._started and self.duration is not None:
            self._started = True
            _say(f'running: trajectory of {self.duration:g} s, goal ({self.goal[0]:g}, '
                 f'{self.goal[1]:g}), tolerance {self._scenario.goal_tolerance:g} m')

    def _judge(self, ns: int, progress: float, odom: tuple[tuple[float, float], float, float]):
        """Judge step ``ns`` by its /odom (``odom``: P_c, v, omega) and /reference (``progress``).
        Each topic arrives in order, so the steps are judged in order, also when the history since
        the end arrives in bursts."""
        if not self._covered:  # not yet known to see every step from the end on: judged then
            self._unjudged.append((ns, progress, odom))
            return
        centre, speed, rate = odom
        self.progress, self._ref_ns = progress, ns
        if len(self._pending_odom) + len(self._pending_reference) > MAX_PENDING:
            self._pending_odom = {k: v for k, v in self._pending_odom.items() if k > ns}
            self._pending_reference = {k: v for k, v in self._pending_reference.items() if k > ns}
        if self.verdict is not None or self.duration is None:
            return
        self._announce()
        t = ns * 1e-9
        assert self.goal is not None  # set with the duration
        distance = math.hypot(centre[0] - self.goal[0], centre[1] - self.goal[1])
        sc = self._scenario
        if self.reached_at is None and bool(goal_reached(progress, self.duration, distance,
                                                         sc.goal_tolerance)):
            self.reached_at = t
        if bool(run_complete(progress, self.duration, distance, speed, rate,
                             goal_tolerance=sc.goal_tolerance, rest_speed=sc.rest_speed,
                             rest_rate=sc.rest_rate)):
            self._decide(EXIT_COMPLETE, f'complete at t={t:.9g} s (at rest at the goal: P_c '
                         f'{distance:.4f} m from the goal, v {speed:.4f} m/s, omega {rate:.4f} rad/s; '
                         f'reached the goal at t={self.reached_at:.9g} s; held {self.held:.3f} s, '
                         f'switches {self.switches})')
            return
        if run_failed(t, self.duration, self.held, self.current_hold, self._scenario.settle_time):
            self._decide(EXIT_NOT_SETTLED, f'not settled: t={t:.9g} s > duration '
                         f'{self.duration:g} s + held {self.held:.3f} s + settle time '
                         f'{self._scenario.settle_time:g} s, not at rest within '
                         f'{self._scenario.goal_tolerance:g} m of the goal (reached it: '
                         f'{"no" if self.reached_at is None else f"at t={self.reached_at:.9g} s"})')

    # --- timers ---------------------------------------------------------------------------------
    def progress_line(self) -> str:
        """``t=<simulated> s / ~<expected> s, mode <m>, switches <n>``, then the real-time factor,
        the wall time elapsed and an estimate of the time left. The expected total is the
        trajectory's duration plus the time held so far, so the estimate grows at each turn."""
        total = f'~{self.duration + self.held:.0f} s' if self.duration is not None else '? s'
        line = (f't={self.t:.1f} s / {total}, mode {self.mode or "-"}, switches {self.switches}')
        now = time.monotonic()
        line += f', {format_duration(now - self._wall_start)} elapsed'
        if self._first_step is not None and self.duration is not None:
            wall0, t0 = self._first_step
            if self.t > t0 and now > wall0:
                factor = (self.t - t0) / (now - wall0)
                line += f', {factor:.2f}x real time, ' + time_left(
                    self.t, self.duration + self.held, self._scenario.settle_time, factor)
        return line

    def _on_progress_timer(self):
        if self.verdict is not None:
            return
        if self.duration is None or self.mode is None:
            if not self._waiting_said:  # said once
                self._waiting_said = True
                _say('waiting for ' + ('/reference_path (the trajectory generator)'
                                       if self.duration is None else
                                       "the first step's /supervisor/state (the supervisor)"))
            return
        (_say_in_place if self._in_place else _say)(self.progress_line())

    def _on_stall_timer(self):
        if self.verdict is None and time.monotonic() - self._last_step_wall > self._wall_timeout:
            self._decide(EXIT_WALL_TIMEOUT, f'stalled: no new step for {self._wall_timeout:g} s '
                         f'of wall time ({self.progress_line()})')

    # --- verdict --------------------------------------------------------------------------------
    def _decide(self, code: int, text: str):
        if self.verdict is not None:
            return
        self.verdict = code
        self.verdict_text = text
        _say(text)
        if self._exit_on_verdict:
            self.context.try_shutdown()

    def report(self) -> dict:
        """The verdict (an ``EXIT_*`` code, None before one) and its line (the bring-up's
        run.json)."""
        return {'verdict': self.verdict, 'reason': self.verdict_text,
                'sim_time_s': self.t, 'switches': self.switches, 'held_s': self.held}


def _exit_status(node: ScenarioMonitorNode) -> int:
    if node.verdict is None:
        _say(f'stopped before a verdict ({node.progress_line()})')
        return EXIT_INTERRUPTED
    return node.verdict


def main(args=None):
    return run_node(ScenarioMonitorNode, args, after_spin=_exit_status,
                    usage=lambda: node_usage(
                        'wmr_tools', 'scenario_monitor', __doc__, MONITOR_SCHEMA,
                        'Exit status: 0 complete, 1 the supervisor reported a fault, 3 P_c did not '
                        'settle at the goal in time, 4 no new step within wall_timeout, 5 stopped '
                        'before a verdict.'))


if __name__ == '__main__':
    sys.exit(main())
