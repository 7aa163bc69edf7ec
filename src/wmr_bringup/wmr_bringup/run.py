"""One run of a scenario on the node graph, in either layout, recorded, until the scenario monitor's
verdict (docs/architecture.md, "Layouts"; docs/nodes.md, "run").

    ros2 run wmr_bringup run --trajectory NAME (--scheme NAME | --scheme-file PATH) --out DIR
        [--layout composed|processes] [--realtime-factor F [--realtime-priority P]] [--cpu N]
        [--params-file FILE ...] [--namespace NS] [--fault-grace S] [--live-view]

It builds the graph from ``wmr_bringup.spec``, starts the listeners (recorder, live view, monitor)
and the control loop -- one process (``composed``, the default) or one process per node
(``processes``) -- behind start gates while it looks for another graph on the domain (refusing to
join one with the same node names in the same namespace; wmr_common.entry.wait_at_gate), opens
the gates, and starts the supervisor last, once the graph is ready for it (read from the ROS
graph: the services offered, the listeners' subscriptions; composed: the loop waits itself). It
waits for the monitor's verdict, or for the first process that stops, and stops the processes in
order: the plant first, the recorder last.

When a process exits during the run (seen at the next look, every ``POLL``, or at once when
SIGCHLD wakes the watch), its hidden watcher node (``_wmr_bringup``) publishes at once on the
latched ``graph_events`` (diagnostic_msgs/DiagnosticArray, one status per node gone:
:func:`wmr_common.codec.encode_graph_events`; docs/nodes.md): the composed loop's exit is all its
nodes gone. A loop node other than the plant gone: the plant stops
the robot and ends the run itself once it is at rest, so the run then ends when the plant stops
(or at the end of ``--fault-grace``), not at the monitor's verdict.

It writes into DIR: ``scenario.yaml`` (this run's parameters, given last to every node),
``logs/<process>.log``, the bag ``bag/`` and ``run.json`` (:mod:`wmr_bringup.record`: the layout,
each process and node with its exit status, the verdict and its reason, per topic the messages
published and recorded, the wall time, the deadline misses). ``run.json`` is first written once
every process has started, with ``"state": "running"``.

Exit status: 0 the monitor reported completion and every process exited 0; 1 the run failed (the
verdict, a process that failed, stopped early or had to be killed); 2 bad arguments, or another
graph on the domain; 3 a node refused its parameters; 130/143 interrupted (SIGINT/SIGTERM).
"""
from __future__ import annotations

import argparse
import errno
import faulthandler
import fcntl
import os
import re
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Sequence

from wmr_common.entry import GATE_VARIABLE, child_environment
from wmr_common.graph import write_parameter_file
from wmr_common.node_support import fifo_permitted
from wmr_common.params import ConfigError, default_config_dir

from . import record
from .spec import LAYOUTS, LOOP_PROCESS, GraphSpec, Process, RunConfig, graph_of

EXIT_COMPLETE, EXIT_FAILED, EXIT_USAGE, EXIT_REFUSED = 0, 1, 2, 3
STOP_TIMEOUT = 5.0            # s a process is given to exit after SIGTERM, then SIGKILL
RECORDER_STOP_TIMEOUT = 10.0  # s the recorder, last, is given to write what it holds and close
LISTENER_READY = 30.0         # s a listener is given to appear on the graph
DISCOVERY_WAIT = 1.5          # s of discovery before deciding that no other graph runs here
FAULT_GRACE = 30              # s a run goes on after a node stopped mid-run, for the verdict
POLL = 0.05                   # s between two looks at the processes
NAMESPACE = re.compile(r'^[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*$')
MONITOR_MEANING: dict[int | None, str] = {
    0: 'complete', 1: 'the supervisor reported a fault', 2: 'refused its parameters',
    3: 'P_c did not settle at the goal in time',
    4: "no verdict within the monitor's wall_timeout", 5: 'stopped before a verdict'}


class UsageError(Exception):
    """A bad argument: one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """Argument errors as one line (UsageError), not the usage and a line."""

    def error(self, message):
        found = re.match(r'argument (\S+): expected one argument', message)
        if found:
            message = f'{found.group(1).split("/")[0]} needs a value'
        raise UsageError(message)


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog='ros2 run wmr_bringup run', allow_abbrev=False,
                description=__doc__.split('\n\n')[0])
    p.add_argument('--trajectory', metavar='NAME',
                   help='sparse | dense | polyline | circle | figure_eight (config/trajectory.yaml)')
    p.add_argument('--scheme', metavar='NAME',
                   help='the automaton config/supervisor_NAME.yaml: 1 the paper\'s hybrid '
                   'automaton, 2 Controller 1 only, 3, nav2_peer, three_mode ...')
    p.add_argument('--scheme-file', metavar='PATH',
                   help='instead of --scheme: the automaton file PATH (and the parameter blocks '
                   'of the controllers it names), from anywhere: a controller package\'s scheme')
    p.add_argument('--out', metavar='DIR', help='run directory: a new or empty directory')
    p.add_argument('--layout', default='composed', choices=LAYOUTS,
                   help='composed (default): the control loop in one process; processes: every '
                   'node its own process')
    p.add_argument('--realtime-factor', default='0', metavar='F',
                   help='0 (default): lockstep; F > 0: the plant paces itself at F x wall time')
    p.add_argument('--realtime-priority', default='0', metavar='P',
                   help='real time only: the control loop under SCHED_FIFO P (1-98; composed: the '
                   'loop thread; processes: each loop node) and the listeners at P + 1')
    p.add_argument('--cpu', default=None, metavar='N',
                   help='pin the control loop to core N (composed: the loop thread; processes: '
                   'the loop nodes) and the listeners to the other cores')
    p.add_argument('--params-file', action='append', default=[], metavar='FILE',
                   help='an extra ROS 2 parameter file given to every node (repeatable)')
    p.add_argument('--namespace', default='', metavar='NS',
                   help='run the whole graph in namespace /NS, so that several robots share a domain')
    p.add_argument('--fault-grace', default=str(FAULT_GRACE), metavar='S',
                   help='after a node other than the plant stops mid-run, wait up to S s for the '
                   f"monitor's verdict (default {FAULT_GRACE}); 0: stop at once")
    p.add_argument('--live-view', action='store_true',
                   help='also start the live view: the graph in Foxglove (config/live_view.yaml)')
    p.add_argument('--config', default=None, help=argparse.SUPPRESS)
    return p


def say(text: str, err: bool = False) -> None:
    print(f'[run] {text}', file=sys.stderr if err else sys.stdout, flush=True)


# --- arguments -------------------------------------------------------------------------------

def check_arguments(args) -> RunConfig:
    """Validate everything before anything starts; a RunConfig, or UsageError / ConfigError."""
    from wmr_scenario.scenario import check_extra_files, load_scenario
    from wmr_supervisor.schemes import scheme_path
    from wmr_trajectory.trajectories import TRAJECTORY_NAMES
    if args.scheme_file is not None:
        if args.scheme:
            raise UsageError('--scheme and --scheme-file exclude each other')
        try:
            args.scheme = scheme_path(args.scheme_file)
        except ConfigError as exc:
            raise UsageError(exc.reason) from None
    for option in ('trajectory', 'scheme', 'out'):
        if not getattr(args, option):
            raise UsageError(f'--{option} is required')
    args.realtime_factor = _number(args.realtime_factor, '--realtime-factor',
                                   'a number >= 0', float, 0.0)
    args.realtime_priority = _number(args.realtime_priority, '--realtime-priority',
                                     'a whole number from 1 to 98', int, 1, 98, zero=True)
    args.fault_grace = _number(args.fault_grace, '--fault-grace',
                               'a whole number of seconds >= 0', int, 0)
    if args.cpu is not None:
        args.cpu = _number(args.cpu, '--cpu', 'a core number', int, 0)
    if args.trajectory not in TRAJECTORY_NAMES:
        raise UsageError(f'--trajectory must be one of: {", ".join(TRAJECTORY_NAMES)} '
                         f'(got {args.trajectory!r})')
    if args.realtime_factor > 100.0:
        raise UsageError(f'--realtime-factor must be <= 100 (got {args.realtime_factor:g})')
    if args.realtime_priority:
        if args.realtime_factor <= 0.0:
            raise UsageError('--realtime-priority needs --realtime-factor F > 0 (in lockstep no '
                             'step has a deadline)')
        if not fifo_permitted(args.realtime_priority + 1):
            raise UsageError(f'--realtime-priority {args.realtime_priority}: SCHED_FIFO priority '
                             f'{args.realtime_priority + 1} is not permitted here (run as root, '
                             'give CAP_SYS_NICE, or raise the rtprio limit: ulimit -r)')
    if args.cpu is not None and args.cpu not in os.sched_getaffinity(0):
        raise UsageError(f'--cpu must be one of the cores this process may use: '
                         f'{", ".join(map(str, sorted(os.sched_getaffinity(0))))} (got {args.cpu})')
    namespace = args.namespace.strip('/')
    if namespace and not NAMESPACE.match(namespace):
        raise UsageError('--namespace must be a ROS namespace such as robot1 or fleet/robot1 '
                         f'(got {args.namespace!r})')
    extras = []
    for path in args.params_file:
        if not os.path.isfile(path) or not os.access(path, os.R_OK):
            raise UsageError(f'--params-file {path!r} is not a readable file')
        extras.append(os.path.abspath(path))
    out = args.out
    if os.path.exists(out) and (not os.path.isdir(out) or os.listdir(out)):
        raise UsageError(f'--out {out!r} exists and is not an empty directory')
    config_dir = os.path.abspath(args.config or default_config_dir())
    check_extra_files(args.scheme, config_dir, extras, '/' + namespace)
    load_scenario(args.trajectory, args.scheme, config_dir, extras)  # every loop node's values
    return RunConfig(args.trajectory, args.scheme, config_dir, tuple(extras), None, namespace,
                     record=recorder_installed(), live_view=args.live_view)


def _number(text: str, option: str, what: str, kind, low, high=None, zero: bool = False):
    """``text`` as ``kind`` within [low, high] (``zero``: 0 too), else UsageError."""
    try:
        value = kind(text)
    except (TypeError, ValueError):
        value = None
    if value is None or value != value or (not (zero and value == 0) and (
            value < low or (high is not None and value > high))):
        raise UsageError(f'{option} must be {what} (got {text!r})')
    return value



def executable(package: str, name: str) -> str:
    """The path ``ros2 run PACKAGE NAME`` executes (the ament index's prefix of the package)."""
    from ament_index_python.packages import get_package_prefix
    return os.path.join(get_package_prefix(package), 'lib', package, name)


def recorder_installed() -> bool:
    try:
        return os.access(executable('wmr_bag', 'recorder'), os.X_OK)
    except (LookupError, ValueError):
        return False


def write_overrides(path: str, args, out: str) -> str:
    """The run's own parameters (after every other file): the trajectory, the bag, the monitor's
    progress style, the real-time factor."""
    sections = {'/**/trajectory_generator': {'trajectory': args.trajectory},
                '/**/recorder': {'output': os.path.join(out, 'bag')}}
    if sys.stdout.isatty():
        sections['/**/scenario_monitor'] = {'progress_style': 'line'}
    if args.realtime_factor:
        sections['/**/plant'] = {'realtime_factor': float(args.realtime_factor)}
    write_parameter_file(Path(path), sections)
    return path


# --- the run ---------------------------------------------------------------------------------

class Interrupted(Exception):
    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class Child:
    """One process of the run."""

    def __init__(self, process: Process, popen: subprocess.Popen, log: str):
        self.spec, self.popen, self.log = process, popen, log
        self.status: int | None = None
        self.killed_after: float | None = None
        self.tee: threading.Thread | None = None
        self.announced = False  # its exit told to the graph (graph_events)
        self.exit_seen_at: float | None = None  # wall time (time.time()) its exit was told
        self.gate: int | None = None  # the write end of its start gate, until opened or closed

    @property
    def name(self) -> str:
        return self.spec.name

    def poll(self) -> int | None:
        if self.status is None:
            self.status = self.popen.poll()
        return self.status

    def running(self) -> bool:
        return self.poll() is None


class Bringup:
    """The graph of one run, its processes and the ROS node that watches the graph."""

    def __init__(self, graph: GraphSpec, args, out: str):
        self.graph, self.args, self.out = graph, args, out
        self.logs = os.path.join(out, 'logs')
        self.reports = os.path.join(out, 'reports')
        self.children: dict[str, Child] = {}
        self.signal: int | None = None
        self.watcher: Any = None  # an rclpy Node from start_watcher (which imports rclpy)
        self.context = None
        self.under_way = False
        self.started_wall = time.monotonic()
        self.run_wall: float | None = None
        self.stop_wall: float | None = None
        self.first_exit: str | None = None
        self.grace_from: float | None = None
        self.events = None           # the graph_events publisher
        self.gone: list = []         # codec.NodeGone of every node whose process exited
        self.ended_at: float | None = None  # wall time (time.time()) the run ended: the stop began
        self._wake: int | None = None  # read end of the signals' wake-up pipe (install_signals)

    # --- signals and the watcher ---
    def install_signals(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        # A child's exit (or a signal) wakes the watch at once rather than at its next poll: the
        # interpreter writes each signal's number to a pipe (signal.set_wakeup_fd) that pause()
        # waits on. A handler that took a lock (threading.Event.set) could deadlock with the main
        # thread it interrupts while that thread holds the same lock.
        self._wake, write_end = os.pipe()
        os.set_blocking(self._wake, False)
        os.set_blocking(write_end, False)
        signal.set_wakeup_fd(write_end, warn_on_full_buffer=False)
        signal.signal(signal.SIGCHLD, lambda *_: None)  # a Python handler: the pipe gets SIGCHLD

    def pause(self) -> None:
        """Wait POLL s, or less if a child process exits meanwhile."""
        assert self._wake is not None  # install_signals, before anything starts
        select.select([self._wake], [], [], POLL)
        try:
            os.read(self._wake, 4096)
        except BlockingIOError:
            pass

    def _on_signal(self, signum, _frame):
        self.signal = signum

    def check_signal(self):
        if self.signal is not None:
            raise Interrupted(self.signal)

    def start_watcher(self):
        import rclpy
        from rclpy.context import Context
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions
        self.context = Context()
        rclpy.init(args=['--ros-args', '--disable-rosout-logs'], context=self.context,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.watcher = Node('_wmr_bringup', namespace='/' + self.graph.config.namespace,
                            context=self.context, enable_rosout=False,
                            start_parameter_services=False)
        from diagnostic_msgs.msg import DiagnosticArray
        from wmr_common.node_support import GRAPH_EVENTS, GRAPH_EVENTS_QOS
        self.events = self.watcher.create_publisher(DiagnosticArray, GRAPH_EVENTS,
                                                    GRAPH_EVENTS_QOS)
        from wmr_common import codec  # imported now: at an exit it costs half a second here
        self._codec = codec

    def announce(self, child: 'Child') -> None:
        """Tell the graph that ``child``'s process exited: every node in it is gone."""
        codec = self._codec
        what = f'its process {child.name} exited with status {_status_text(child.status)}'
        for node in child.spec.nodes:
            self.gone.append(codec.NodeGone(node.name, child.name,
                                            record.shell_status(child.status), what,
                                            not node.listener))
        assert self.events is not None  # created with the watcher, before any process starts
        self.events.publish(codec.encode_graph_events(time.time_ns(), self.gone))
        child.exit_seen_at = time.time()

    def stop_watcher(self):
        if self.watcher is not None:
            self.watcher.destroy_node()
            self.watcher = None
        self.events = None
        if self.context is not None:
            self.context.try_shutdown()
            self.context = None

    def nodes_on_graph(self) -> set[str]:
        """The names of the nodes in the graph's namespace that the ROS graph has."""
        namespace = '/' + self.graph.config.namespace
        return {name for name, ns in self.watcher.get_node_names_and_namespaces()
                if ns == namespace}

    def other_graph(self) -> list[str]:
        """This graph's node names that a graph already running here has (after discovery)."""
        deadline = time.monotonic() + DISCOVERY_WAIT
        names = set(self.graph.graph_node_names())
        while True:
            self.check_signal()
            found = sorted(names & self.nodes_on_graph())
            if found or time.monotonic() > deadline:
                return found
            time.sleep(POLL)

    # --- processes ---
    def command(self, process: Process) -> list[str]:
        args, layout = self.args, self.args.layout
        prefix = []
        if args.realtime_priority and (process.listener or layout == 'processes'):
            priority = args.realtime_priority + (1 if process.listener else 0)
            prefix = ['chrt', '-f', str(priority)]
        if process.name == LOOP_PROCESS:
            wait_for = [n.name for n in self.graph.nodes if n.listener and n.name != 'live_view']
            command = [executable('wmr_bringup', 'loop'), '--scheme', self.graph.config.scheme,
                       '--config', self.graph.config.config_dir]
            for path in self.graph.config.extra_files:
                command += ['--params-file', path]
            command += ['--params-file', self.graph.config.overrides_file]  # type: ignore[list-item]  # main() sets it
            if self.graph.config.namespace:
                command += ['--namespace', self.graph.config.namespace]
            if wait_for:
                command += ['--wait-for', ','.join(wait_for)]
            if args.realtime_priority:
                command += ['--realtime-priority', str(args.realtime_priority)]
            if args.cpu is not None:
                command += ['--cpu', str(args.cpu)]
            return prefix + command
        (node,) = process.nodes
        return prefix + [executable(node.package, node.executable),
                         *node.ros_arguments(self.graph.config.namespace)]

    def cores(self, process: Process) -> set[int] | None:
        """The cores ``process`` may run on (None: any). With ``--cpu N`` the core N is the loop's
        own: a loop node's process runs on it (processes; composed, the loop pins its thread
        itself), a listener on every other core, so that it never takes the loop's core."""
        cpu = self.args.cpu
        if cpu is None:
            return None
        if process.listener:
            return (os.sched_getaffinity(0) - {cpu}) or None
        return {cpu} if self.args.layout == 'processes' else None

    def start(self, process: Process, gated: bool = False) -> Child:
        """Start ``process``; ``gated``: behind a start gate (wmr_common.entry.wait_at_gate)."""
        log = os.path.join(self.logs, f'{process.name}.log')
        env = child_environment(dict(os.environ, PYTHONUNBUFFERED='1'))
        env['WMR_REPORT_DIR'] = self.reports
        cores = self.cores(process)
        tee = process.name == 'scenario_monitor'
        read_end, gate = os.pipe() if gated else (None, None)
        if read_end is not None:
            env[GATE_VARIABLE] = str(read_end)
        try:
            with open(log, 'w', encoding='utf-8') as f:
                popen = subprocess.Popen(
                    self.command(process), stdout=subprocess.PIPE if tee else f,
                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env, process_group=0,
                    pass_fds=() if read_end is None else (read_end,),
                    preexec_fn=(lambda: os.sched_setaffinity(0, cores)) if cores else None)
        finally:
            if read_end is not None:
                os.close(read_end)
        child = Child(process, popen, log)
        child.gate = gate
        if tee:  # the monitor's progress and verdict on this terminal too
            child.tee = threading.Thread(target=_tee, args=(popen.stdout, log), daemon=True)
            child.tee.start()
        self.children[process.name] = child
        return child

    def wait_for_node(self, child: Child, timeout: float = LISTENER_READY) -> bool:
        """Wait until ``child``'s node is on the ROS graph; False if it stops first or times out."""
        deadline = time.monotonic() + timeout
        name = child.spec.nodes[0].name
        while name not in self.nodes_on_graph():
            self.check_signal()
            if not child.running() or time.monotonic() > deadline:
                return False
            time.sleep(POLL)
        return True

    def wait_until_ready(self) -> list[str]:
        from .composition import wait_until_ready
        alive = lambda: all(c.running() for c in self.children.values())  # noqa: E731 - a one-line local function
        left = wait_until_ready(self.watcher, self.graph,
                                stop=lambda: self.signal is not None or not alive())
        self.check_signal()
        return left

    def start_gated(self) -> None:
        """Start every process but the supervisor of the processes layout, behind start gates:
        they import while the bring-up looks for another graph, and join the domain once
        :meth:`open_gates` (or end, having joined nothing, at :meth:`close_gates`)."""
        for process in self.graph.processes(self.args.layout):
            if process.name != 'supervisor':
                self.start(process, gated=True)

    def open_gates(self) -> None:
        for child in self.children.values():
            if child.gate is not None:
                try:
                    os.write(child.gate, b'1')
                except OSError:  # it has ended: its exit is seen as any other
                    pass
                os.close(child.gate)
                child.gate = None

    def close_gates(self) -> None:
        """End the processes still at their gate (status 0) and wait for them."""
        gated = [c for c in self.children.values() if c.gate is not None]
        for child in gated:
            os.close(child.gate)  # type: ignore[arg-type]  # not None, above
            child.gate = None
        deadline = time.monotonic() + STOP_TIMEOUT
        for child in gated:
            while child.running() and time.monotonic() < deadline:
                time.sleep(POLL / 5)
            if child.running():  # not at its gate yet after STOP_TIMEOUT: still importing
                _signal(child.popen, signal.SIGKILL)
                child.status = child.popen.wait()
            if child.tee is not None:
                child.tee.join(timeout=5.0)

    def start_graph(self) -> bool:
        """The gates open: the processes started together (each spends its first seconds
        importing; the first step waits for the listeners' subscriptions, the supervisor's
        start-up), the live view's address once its node is there, and in the processes layout
        the supervisor once the graph is ready for it. False if a process stopped before the
        graph was up."""
        self.open_gates()
        live_view = self.children.get('live_view')
        if live_view is not None:
            if not self.wait_for_node(live_view):
                return False
            url = _live_view_url(live_view.log)
            if url:
                say(f'live view: connect Foxglove to {url} (layout: docs/foxglove/wmr_layout.json)')
        supervisor = next((p for p in self.graph.processes(self.args.layout)
                           if p.name == 'supervisor'), None)
        if supervisor is not None:
            left = self.wait_until_ready()
            if not all(c.running() for c in self.children.values()):
                return False
            if left:
                say(f'not ready after the wait: {", ".join(left)}; the supervisor starts '
                    'anyway', err=True)
            self.start(supervisor)
        return True

    def watch(self) -> None:
        """Until the verdict, the loop's end, or the first process that stops (after the fault
        grace, once the run is under way)."""
        plant = LOOP_PROCESS if self.args.layout == 'composed' else 'plant'
        stepping = self.graph.qualified('supervisor/state')
        while True:
            self.check_signal()
            now = time.monotonic()
            if not self.under_way:   # the graph cache of the watcher: no round trip
                self.under_way = self.watcher.count_publishers(stepping) > 0
                if self.under_way:
                    say(f'stepping: the supervisor publishes its state '
                        f'({now - self.started_wall:.1f} s after the start)')
            for child in self.children.values():
                if child.poll() is not None and not child.announced:
                    child.announced = True
                    self.announce(child)
                    if self.first_exit is None:
                        self.first_exit = child.name
            ended = [c.name for c in self.children.values() if c.status is not None]
            # The plant's end is the run's; a recorder that stopped (its disk full) leaves a run
            # nothing more of which would be kept.
            if plant in ended or 'recorder' in ended:
                return
            loop_gone = [n for n in ended if not self.children[n].spec.listener]
            if loop_gone and self.under_way and self.args.fault_grace > 0:
                # the plant stops the robot and then the run (graph_events); the monitor's
                # verdict, which may come first, does not end it
                if self.grace_from is None:
                    self.grace_from = now
                    child = self.children[loop_gone[0]]
                    say(f'{child.name} stopped during the run (status '
                        f'{_status_text(child.status)}): waiting up to {self.args.fault_grace} s '
                        'for the plant to bring the robot to rest', err=True)
                elif now - self.grace_from > self.args.fault_grace:
                    say(f'the plant did not stop within {self.args.fault_grace} s of '
                        f'{loop_gone[0]} stopping: stopping the graph', err=True)
                    return
                self.pause()
                continue
            if 'scenario_monitor' in ended:
                return
            if ended:
                if self.grace_from is None:
                    child = self.children[ended[0]]
                    if not (self.under_way and self.args.fault_grace > 0):
                        return
                    self.grace_from = now
                    say(f'{child.name} stopped during the run (status '
                        f'{_status_text(child.status)}): waiting up to {self.args.fault_grace} s '
                        "for the monitor's verdict", err=True)
                elif now - self.grace_from > self.args.fault_grace:
                    say(f'no verdict within {self.args.fault_grace} s of {self.first_exit} '
                        'stopping: stopping the graph', err=True)
                    return
            self.pause()

    def stop_all(self):
        """Stop the processes group by group (GraphSpec.stop_order); SIGKILL after the timeout.
        Those still at their start gate end by its closing."""
        started = time.monotonic()
        self.close_gates()
        for group in self.graph.stop_order(self.args.layout):
            children = [self.children[n] for n in group if n in self.children]
            timeout = RECORDER_STOP_TIMEOUT if group == ['recorder'] else STOP_TIMEOUT
            for child in children:
                if child.running():
                    _signal(child.popen, signal.SIGTERM)
            deadline = time.monotonic() + timeout
            for child in children:
                while child.running() and time.monotonic() < deadline:
                    time.sleep(POLL)
                if child.running():
                    _signal(child.popen, signal.SIGKILL)
                    child.killed_after = timeout
                    say(f'{child.name} did not exit within {timeout:g} s of SIGTERM: killed',
                        err=True)
                child.status = child.popen.wait()
                if child.tee is not None:
                    child.tee.join(timeout=5.0)
        self.stop_wall = time.monotonic() - started


def _signal(popen: subprocess.Popen, sig: int) -> None:
    try:
        popen.send_signal(sig)
    except OSError:
        pass


def _tee(stream, log: str) -> None:
    with open(log, 'a', encoding='utf-8') as f:
        for line in iter(stream.readline, b''):
            text = line.decode(errors='replace')
            f.write(text)
            f.flush()
            sys.stdout.write(text)
            sys.stdout.flush()


def _live_view_url(log: str) -> str | None:
    """The live view's address (it names it on start-up); None if not yet said."""
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        try:
            with open(log, encoding='utf-8', errors='replace') as f:
                found = re.search(r'ws://\S+', f.read())
        except OSError:
            found = None
        if found:
            return found.group(0)
        time.sleep(POLL)
    return None


def _status_text(status: int | None) -> str:
    if status is None:
        return '?'
    if status < 0:
        return f'{128 - status} (killed by {signal.Signals(-status).name})'
    return str(status)


def _first_error(log: str) -> str:
    """The one-line message of a node that refused its parameters, or its log's last line."""
    try:
        with open(log, encoding='utf-8', errors='replace') as f:
            lines = f.read().splitlines()
    except OSError:
        return ''
    for line in lines:
        if re.match(r'^\[[^]]*\] error: ', line):
            return line
    return lines[-1] if lines else ''


def _tail(log: str, n: int) -> str:
    try:
        with open(log, encoding='utf-8', errors='replace') as f:
            return '\n'.join('    ' + line for line in f.read().splitlines()[-n:])
    except OSError:
        return ''


# --- the verdict -----------------------------------------------------------------------------

def conclude(b: Bringup, interrupted: int | None) -> int:
    """Print what happened, write run.json, and return the exit status."""
    children = list(b.children.values())
    statuses = {c.name: c.status for c in children}
    refused = [c for c in children if c.status == 2 and c.killed_after is None]
    monitor = b.children.get('scenario_monitor')
    complete = (interrupted is None and monitor is not None and monitor.status == 0)
    failed, notes = False, []
    for c in refused:
        say(f'{c.name} refused its parameters: {_first_error(c.log)}', err=True)
    if interrupted is None and not refused and b.first_exit not in (None, 'scenario_monitor'):
        failed = True
        say(f'{b.first_exit} stopped before the end of the run (status '
            f'{_status_text(statuses[b.first_exit])})', err=True)  # type: ignore[index]  # not None here
    if interrupted is None and not refused:
        for c in children:
            if c.killed_after is not None and complete and c.name != 'recorder':
                notes.append(f'{c.name} was slow to stop after the run had completed (killed after '
                             f'{c.killed_after:g} s of SIGTERM); the verdict and the bag stand')
            elif c.killed_after is not None:
                say(f'{c.name}: killed (SIGKILL) after {c.killed_after:g} s; last lines of '
                    f'logs/{c.name}.log:\n{_tail(c.log, 15)}', err=True)
                failed = True
            elif c.name == 'scenario_monitor' and c.status != 0:
                say(f'scenario_monitor: {MONITOR_MEANING.get(c.status, "status")} (status '
                    f'{_status_text(c.status)}); last lines of logs/{c.name}.log:\n'
                    f'{_tail(c.log, 5)}', err=True)
                failed = True
            elif c.status != 0:
                say(f'{c.name} exited with status {_status_text(c.status)}; last lines of '
                    f'logs/{c.name}.log:\n{_tail(c.log, 15)}', err=True)
                failed = True
    bag = os.path.join(b.out, 'bag')
    # Under way once the plant has taken a step (the supervisor's state seen on the graph, or the
    # plant's report at its stop: a stop can come before the bring-up saw the supervisor).
    steps = record.node_reports(b.reports).get('plant', {}).get('steps') or 0
    b.under_way = b.under_way or steps > 0
    if not b.under_way and os.path.exists(bag):
        shutil.rmtree(bag, ignore_errors=True)
        say(f'the run never started: removed {bag}')
    if interrupted is not None:
        status = 128 + interrupted
    elif refused:
        status = EXIT_REFUSED
    elif complete and not failed:
        status = EXIT_COMPLETE
    else:
        status = EXIT_FAILED
    run = record.run_record(b, status, interrupted)
    record.write(os.path.join(b.out, record.RUN_JSON), run)
    # one word a process, as a shell gives a status (128 + N: ended by signal N)
    say('exit status: ' + ' '.join(f'{n}={"?" if s is None else record.shell_status(s)}'
                                   for n, s in statuses.items()))
    wall = b.run_wall if b.run_wall is not None else time.monotonic() - b.started_wall
    if status == EXIT_COMPLETE:
        where = f'logs in {b.logs}' + (f', bag {bag}' if os.path.exists(bag) else '')
        say(f'complete in {wall:.1f} s of wall time (the graph stopped in {b.stop_wall:.1f} s); '
            f'{where}')
        for note in notes:
            say(f'note: {note}')
    elif status == EXIT_REFUSED:
        say(f'failed: a node refused its parameters (wall {wall:.1f} s); logs in {b.logs}')
    elif interrupted is not None:
        say(f'interrupted after {wall:.1f} s of wall time; kept: logs in {b.logs}'
            + (f', bag {bag}' if os.path.exists(bag) else ''), err=True)
    else:
        say(f'failed after {wall:.1f} s of wall time ({run["verdict"]["reason"] or "no verdict"});'
            f' logs in {b.logs}')
    return status


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args, unknown = parser().parse_known_args(argv)
        if unknown:
            raise UsageError(f'unknown argument {unknown[0]!r}')
        config = check_arguments(args)
    except (UsageError, ConfigError) as exc:
        print(f'[run] error: {exc} (--help: the usage)', file=sys.stderr)
        return EXIT_USAGE
    created = not os.path.exists(args.out)
    try:
        os.makedirs(os.path.join(args.out, 'logs'), exist_ok=True)
        os.makedirs(os.path.join(args.out, 'reports'), exist_ok=True)
    except OSError as exc:
        print(f'[run] error: --out {args.out!r}: cannot create it ({exc.strerror})',
              file=sys.stderr)
        return EXIT_USAGE
    out = os.path.abspath(args.out)
    overrides = write_overrides(os.path.join(out, 'scenario.yaml'), args, out)
    config = RunConfig(**{**config.__dict__, 'overrides_file': overrides})
    graph = graph_of(config)
    b = Bringup(graph, args, out)
    b.install_signals()
    say(f'{args.trajectory}, scheme {args.scheme}, layout {args.layout}'
        + (f', realtime factor {args.realtime_factor:g}' if args.realtime_factor else '')
        + (f', SCHED_FIFO {args.realtime_priority} (listeners {args.realtime_priority + 1})'
           if args.realtime_priority else '')
        + (f', namespace /{config.namespace}' if config.namespace else '')
        + f', run directory {out}')
    if not config.record:
        say('the run is not recorded: the recorder (wmr_bag) is not installed')
    interrupted = None
    domain = os.environ.get('ROS_DOMAIN_ID', '').strip() or '0'
    refusal = (f'[run] error: a graph already runs on ROS_DOMAIN_ID {domain} in namespace '
               f'/{config.namespace} ({{}}): give this run its own namespace (--namespace NS) or '
               'its own domain (ROS_DOMAIN_ID)')
    _, holder = claim_graph(config.namespace, out)  # its descriptor stays open: the claim held
    if holder is not None:
        print(refusal.format(f'{holder} holds it'), file=sys.stderr)
        _empty(out, created)
        return EXIT_USAGE
    try:
        b.start_watcher()
        b.start_gated()
        others = b.other_graph()
        if others:
            # said at once; the gated processes, perhaps still importing, end after it
            print(refusal.format(f'its nodes {", ".join(others)} are there'), file=sys.stderr)
            b.close_gates()
            _empty(out, created)
            return EXIT_USAGE
        if b.start_graph():
            record.write(os.path.join(out, record.RUN_JSON), record.run_record(b, None, None))
            b.watch()
        else:
            for child in b.children.values():
                if child.poll() is not None and b.first_exit is None:
                    b.first_exit = child.name
    except Interrupted as exc:
        interrupted = exc.signum
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        say('interrupted: stopping every node', err=True)
    b.run_wall = time.monotonic() - b.started_wall
    b.ended_at = time.time()
    # A stop that outlasts every timeout of its groups prints where each thread of the bring-up
    # is (a stop that never ended was seen once: docs/faults.md).
    try:
        faulthandler.dump_traceback_later(STOP_TIMEOUT * len(b.graph.stop_order(args.layout))
                                          + RECORDER_STOP_TIMEOUT + 10.0, file=sys.stderr)
    except (AttributeError, ValueError, OSError):  # a stderr without a file descriptor
        pass
    try:
        b.stop_all()
    finally:
        b.stop_watcher()
        faulthandler.cancel_dump_traceback_later()
    return conclude(b, interrupted)


def claim_graph(namespace: str, out: str) -> tuple[int | None, str | None]:
    """Claim this machine's graph on the domain (``ROS_DOMAIN_ID``) in ``namespace`` for this run:
    ``(fd, None)``, the claim held until the process ends (an exclusive ``flock`` on
    ``wmr-graph-<domain>-<namespace>.lock`` in ``$XDG_RUNTIME_DIR`` or the temporary directory,
    released by the kernel however the run ends), or ``(None, holder)`` when another run on this
    machine holds it (``holder``: its process id and run directory). The discovery wait of
    :meth:`Bringup.other_graph` sees graphs on other machines and nodes started without the
    bring-up, but only those whose discovery has arrived within it; this claim sees a run on the
    same machine however slow the machine is. ``(None, None)``: no claim (the file cannot be
    opened, another user's perhaps, or discovery is off, ``ROS_AUTOMATIC_DISCOVERY_RANGE=OFF``,
    where no two graphs meet)."""
    if os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').upper() == 'OFF':
        return None, None
    domain = os.environ.get('ROS_DOMAIN_ID', '').strip() or '0'
    folder = os.environ.get('XDG_RUNTIME_DIR') or tempfile.gettempdir()
    name = f'wmr-graph-{domain}-{namespace.replace("/", ".") or "root"}.lock'
    try:
        fd = os.open(os.path.join(folder, name), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    except OSError:
        return None, None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        holder = os.pread(fd, 4096, 0).decode('utf-8', 'replace').strip()
        os.close(fd)
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
            return None, holder or 'another run'
        return None, None
    try:
        os.fchmod(fd, 0o666)  # a second user's run can take the claim once this one is over
    except OSError:
        pass
    os.ftruncate(fd, 0)
    os.pwrite(fd, f'the run with process id {os.getpid()}, run directory {out}\n'.encode(), 0)
    return fd, None


def _empty(path: str, created: bool) -> None:
    """Remove what this run wrote into ``path`` (a run refused before it started), and ``path``
    itself if the run ``created`` it."""
    for name in ('logs', 'reports', 'scenario.yaml'):
        target = os.path.join(path, name)
        if os.path.isdir(target):
            shutil.rmtree(target, ignore_errors=True)
        elif os.path.exists(target):
            os.remove(target)
    if created:
        try:
            os.rmdir(path)
        except OSError:
            pass


if __name__ == '__main__':
    sys.exit(main())
