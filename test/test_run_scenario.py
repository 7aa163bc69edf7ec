"""scripts/run_scenario.sh and the scenario monitor whose verdict it reports.

* argument validation (no processes started);
* the scenario monitor in one process (test/graph.py) with scripted inputs: every verdict;
* separate processes through run_scenario.sh: a node that refuses its parameters, the dense
  trajectory under Scheme 1 to completion (checked against the plant's counts, the bag and the
  offline runner), and SIGINT in the middle of a run.

The multi-process tests need the controller and supervisor nodes; they are skipped, saying so,
while those modules are missing.
"""
import importlib.util
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path as PathMsg
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from wmr_tools.monitor_node import (EXIT_COMPLETE, EXIT_FAULT, EXIT_NOT_SETTLED,
                                       EXIT_WALL_TIMEOUT, ScenarioMonitorNode)
from wmr_common.node_support import LATCHED_QOS, STEP_QOS, fifo_permitted

sys.path.insert(0, str(Path(__file__).resolve().parent))
from wmr_common.graph import Graph, write_parameter_file
from scenario_process import (ScenarioRun, assert_recorded_every_step, domain_id,
                              expected_statuses, odom_sequence)

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / 'scripts' / 'run_scenario.sh'
NS = 1_000_000_000
NODES = ('plant', 'trajectory_generator', 'position_controller', 'heading_controller',
         'supervisor', 'scenario_monitor')
GRAPH_MODULES = ('wmr_controllers.controller_node',
                 'wmr_supervisor.supervisor_node')
_missing = [m for m in GRAPH_MODULES if importlib.util.find_spec(m) is None]
needs_graph = pytest.mark.skipif(bool(_missing), reason=f'not in the tree yet: {", ".join(_missing)}')


def run_script(*args, timeout=60.0):
    return subprocess.run(['bash', str(SCRIPT), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


def exit_statuses(output: str) -> dict:
    """Process name -> exit status, from the run's `exit status:` line."""
    line = re.findall(r'^\[run\] exit status:(.*)', output, re.M)[-1]
    return {name: value for name, value in (item.split('=') for item in line.split())}


# --- arguments -------------------------------------------------------------------------------------
@pytest.mark.parametrize('args, message', [
    ((), '--trajectory is required'),
    (('--trajectory', 'dense', '--out', '{out}'), '--scheme is required'),
    (('--trajectory', 'dense', '--scheme', '1'), '--out is required'),
    (('--trajectory', 'dense', '--scheme', 'no_such_scheme', '--out', '{out}'),
     "unknown scheme 'no_such_scheme'"),
    (('--trajectory', 'zigzag', '--scheme', '1', '--out', '{out}'), '--trajectory must be one of'),
    (('--trajectory', 'dense', '--scheme', '1', '--out', '{out}', '--realtime-factor', 'fast'),
     '--realtime-factor must be a number'),
    (('--trajectory', 'dense', '--scheme', '1', '--out', '{out}', '--realtime-factor', '-1'),
     '--realtime-factor must be a number'),
    (('--trajectory', 'dense', '--scheme', '1', '--out', '{out}', '--realtime-factor', '1000'),
     '--realtime-factor must be <= 100'),
    (('--trajectory', 'dense', '--scheme', '1', '--out', '{out}', '--params-file', '/no/such.yaml'),
     "is not a readable file"),
    (('--trajectory', 'dense', '--scheme-file', '/no/such.yaml', '--out', '{out}'),
     "--scheme-file '/no/such.yaml' is not a readable file"),
    (('--trajectory', 'dense', '--scheme', '1', '--scheme-file', '/no/such.yaml', '--out', '{out}'),
     '--scheme and --scheme-file exclude each other'),
    (('--trajectory', 'dense', '--scheme', '1', '--out', '{out}', '--frobnicate'),
     "unknown argument '--frobnicate'"),
    (('--trajectory', 'dense', '--scheme', '1', '--out', '{out}', '--params-file'),
     '--params-file needs a value'),
    (('--trajectory', 'dense', '--scheme', '1', '--out', '{full}'), 'is not an empty directory'),
    (('--trajectory', 'dense', '--scheme', '1', '--out', '{out}', '--realtime-priority', '50'),
     '--realtime-priority needs --realtime-factor F > 0'),
    (('--trajectory', 'dense', '--scheme', '1', '--out', '{out}', '--realtime-factor', '0',
      '--realtime-priority', '50'), '--realtime-priority needs --realtime-factor F > 0'),
    (('--trajectory', 'dense', '--scheme', '1', '--out', '{out}', '--realtime-factor', '1',
      '--realtime-priority', '99'), '--realtime-priority must be a whole number from 1 to 98'),
    (('--trajectory', 'dense', '--scheme', '1', '--out', '{out}', '--realtime-factor', '1',
      '--realtime-priority', 'high'), '--realtime-priority must be a whole number from 1 to 98'),
])
def test_bad_arguments_are_refused_before_anything_starts(tmp_path, args, message):
    out = tmp_path / 'run'
    full = tmp_path / 'full'
    full.mkdir()
    (full / 'something').write_text('x')
    result = run_script(*(a.format(out=out, full=full) for a in args))
    assert result.returncode == 2, result.stdout + result.stderr
    assert message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr  # one line, no usage
    assert not out.exists()


@pytest.mark.skipif(shutil.which('setpriv') is None or not fifo_permitted(2),
                    reason='needs setpriv, and SCHED_FIFO permitted here to take the permission away')
def test_a_realtime_priority_the_process_may_not_have_is_refused_before_anything_starts(tmp_path):
    """Without CAP_SYS_NICE (and with no rtprio limit) SCHED_FIFO is not permitted: one error
    line naming the way out, exit 2, nothing started."""
    out = tmp_path / 'run'
    result = subprocess.run(
        ['setpriv', '--inh-caps=-sys_nice', '--bounding-set=-sys_nice', 'bash', str(SCRIPT),
         '--trajectory', 'dense', '--scheme', '1', '--out', str(out), '--realtime-factor', '1',
         '--realtime-priority', '1'], capture_output=True, text=True, timeout=60, cwd=ROOT)
    if 'setpriv:' in result.stderr:
        pytest.skip(f'setpriv cannot drop CAP_SYS_NICE here: {result.stderr.strip()}')
    assert result.returncode == 2, result.stdout + result.stderr
    assert ('--realtime-priority 1: SCHED_FIFO priority 2 is not permitted here' in result.stderr
            ), result.stderr
    assert not out.exists()


def _session_processes(session: int):
    """(node name, pid, /proc/<pid>/stat fields after the name) of each node process of the
    session (the bring-up itself left out)."""
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f'/proc/{entry}/stat').read_text().rsplit(')', 1)[1].split()
            argv = Path(f'/proc/{entry}/cmdline').read_bytes().decode(errors='replace').split('\0')
        except OSError:
            continue
        if (int(stat[3]) != session or '/lib/wmr_' not in ' '.join(argv[:2])
                or '/lib/wmr_bringup/run' in ' '.join(argv[:2])):
            continue
        names = [a.split(':=', 1)[1] for a in argv if a.startswith('__node:=')]
        yield (names[-1] if names else argv[1].rsplit('/', 1)[-1]), int(entry), stat


def _scheduling_of_session(session: int) -> dict[str, tuple[int, int]]:
    """(policy, real-time priority) of each node process of the session, by node name, from
    /proc/<pid>/stat (fields 41 and 40)."""
    return {name: (int(stat[38]), int(stat[37])) for name, _, stat in _session_processes(session)}


@needs_graph
@pytest.mark.skipif(not fifo_permitted(12), reason='SCHED_FIFO is not permitted here')
@pytest.mark.parametrize('layout', ['processes', 'composed'])
def test_realtime_priority_runs_the_loop_under_sched_fifo_and_the_listeners_above_it(tmp_path,
                                                                                    layout):
    """--realtime-priority 11 in real time: the loop runs under SCHED_FIFO 11 (every node process;
    composed: the loop thread, the main thread of the loop process), the recorder and monitor
    under SCHED_FIFO 12 (as the kernel reports each process); the run completes, every process
    exits 0 and every step is recorded. (A straight 0.5 m, 3.3 s simulated, 6.6 s of wall time:
    the loop under SCHED_FIFO takes the cores from everything else on the machine while it runs.)"""
    sched_fifo = 1
    loop = (('plant', 'trajectory_generator', 'position_controller', 'heading_controller',
             'supervisor') if layout == 'processes' else ('loop',))
    expected = {**{name: (sched_fifo, 11) for name in loop},
                'recorder': (sched_fifo, 12), 'scenario_monitor': (sched_fifo, 12)}
    seen = {}
    straight = {'trajectory_generator': {'polyline.waypoints': [0.0, 0.0, 0.5, 0.0]}}
    with ScenarioRun(tmp_path / 'run', domain_id(), layout=layout, params=straight,
                     args=('--realtime-factor', '0.5', '--realtime-priority', '11')) as run:
        deadline = time.monotonic() + 120
        while run.returncode is None and time.monotonic() < deadline and seen != expected:
            seen.update(_scheduling_of_session(run.pid))
            time.sleep(0.2)
        run.wait(300)
    assert run.returncode == 0, run.report()
    assert seen == expected, seen
    assert run.record()['plant']['scheduling'] == 'SCHED_FIFO 11'
    assert run.statuses() == expected_statuses(run.out / 'logs', run.statuses()), run.report()
    assert_recorded_every_step(run)


def _affinity_of_session(session: int) -> dict[str, set[int]]:
    """The cores each node process of the session (its main thread: the composed loop's thread)
    may run on, by node name."""
    found = {}
    for name, pid, _ in _session_processes(session):
        try:
            found[name] = os.sched_getaffinity(pid)
        except OSError:
            continue
    return found


@needs_graph
@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason='--cpu needs two cores or more')
@pytest.mark.parametrize('layout', ['processes', 'composed'])
def test_cpu_gives_the_loop_its_own_core_and_the_listeners_the_others(tmp_path, layout):
    """--cpu N: the loop runs on core N alone (every loop node process; composed: the loop thread,
    set by the loop once its nodes exist), the recorder and the monitor on every other core. Once
    every process has been seen so, a Ctrl-C ends the run (130, or 0 had it completed; every node its own process on one
    core, the whole short run would take some 30 s)."""
    cores = os.sched_getaffinity(0)
    loop_core = max(cores)
    loop = (('plant', 'trajectory_generator', 'position_controller', 'heading_controller',
             'supervisor') if layout == 'processes' else ('loop',))
    expected = {**{name: {loop_core} for name in loop},
                'recorder': cores - {loop_core}, 'scenario_monitor': cores - {loop_core}}
    seen = {}
    with ScenarioRun(tmp_path / 'run', domain_id(), layout=layout,
                     args=('--cpu', str(loop_core))) as run:
        deadline = time.monotonic() + 120
        while run.returncode is None and time.monotonic() < deadline and seen != expected:
            seen.update(_affinity_of_session(run.pid))
            time.sleep(0.2)
        if run.process.poll() is None:
            os.kill(run.pid, signal.SIGINT)
        run.wait(120)
    assert seen == expected, seen
    assert run.returncode in (0, 130), run.report()  # complete before the Ctrl-C, or ended by it


def test_help(tmp_path):
    result = run_script('--help')
    assert result.returncode == 0 and '--trajectory NAME' in result.stdout


# --- the scenario monitor in one process -----------------------------------------------------------
def stamp(t: float) -> Time:
    ns = round(t * NS)
    return Time(sec=ns // NS, nanosec=ns % NS)


class Scripted(Node):
    """Publishes what the monitor reads: a path ending at (1, 0) after 1 s, events, supervisor
    states, references and odometry."""

    def __init__(self, **kwargs):
        super().__init__('scripted', **kwargs)
        self.path = self.create_publisher(PathMsg, '/reference_path', LATCHED_QOS)
        self.events = self.create_publisher(DiagnosticArray, '/reference_events', LATCHED_QOS)
        self.state = self.create_publisher(DiagnosticArray, '/supervisor/state', STEP_QOS)
        self.reference = self.create_publisher(MultiDOFJointTrajectory, '/reference', STEP_QOS)
        self.odom = self.create_publisher(Odometry, '/odom', STEP_QOS)

    def send_path(self, goal=(1.0, 0.0), duration=1.0):
        msg = PathMsg()
        for x, t in ((0.0, 0.0), (goal[0], duration)):
            pose = PoseStamped()
            pose.header.stamp = stamp(t)
            pose.pose.position.x, pose.pose.position.y = x, goal[1] if x else 0.0
            msg.poses.append(pose)
        self.path.publish(msg)

    def event(self, t, kind):
        self.events.publish(DiagnosticArray(header=_header(t), status=[DiagnosticStatus(name=kind)]))

    def step(self, t, progress=None, x=None, mode='track', level=DiagnosticStatus.OK, edge=None,
             v=0.0, omega=0.0):
        values = [KeyValue(key='mode', value=mode)]
        if edge:
            values.append(KeyValue(key='transition.edge', value=edge))
        self.state.publish(DiagnosticArray(header=_header(t), status=[DiagnosticStatus(
            level=level, name='supervisor', message=mode, values=values)]))
        if progress is not None:
            self.reference.publish(_reference(t, progress))
        if x is not None:
            self.odom.publish(_odom(t, x, v, omega))


def _reference(t, progress) -> MultiDOFJointTrajectory:
    ref = MultiDOFJointTrajectory(header=_header(t))
    point = MultiDOFJointTrajectoryPoint()
    point.time_from_start.sec, point.time_from_start.nanosec = divmod(round(progress * NS), NS)
    ref.points = [point]
    return ref


def _odom(t, x, v=0.0, omega=0.0) -> Odometry:
    odom = Odometry(header=_header(t))
    odom.pose.pose.position.x = x
    odom.pose.pose.orientation.w = 1.0
    odom.twist.twist.linear.x, odom.twist.twist.angular.z = v, omega
    return odom


def _header(t):
    msg = DiagnosticArray().header
    msg.stamp = stamp(t)
    return msg


def monitor_graph(tmp_path, **params):
    graph = Graph(tmp_path, overrides={'scenario_monitor': params} if params else None)
    scripted = graph.add(Scripted)
    monitor = graph.add(ScenarioMonitorNode, exit_on_verdict=False)
    scripted.send_path()
    graph.spin_until(lambda: monitor.duration is not None, 10.0, 'the path')
    return graph, scripted, monitor


def test_monitor_completes_when_the_reference_ended_and_p_c_is_at_the_goal(tmp_path, capsys):
    graph, s, monitor = monitor_graph(tmp_path)
    d = 0.01  # robot.d of config/robot.yaml: P_c = P_o + d (cos yaw, sin yaw)
    with graph:
        s.step(0.5, edge='corner', mode='turn')
        s.event(0.5, 'hold')
        s.step(0.8)
        s.event(0.8, 'release')
        graph.spin_until(lambda: monitor.switches == 1 and monitor.events == ['hold', 'release'], 5.0, 'events')
        assert monitor.held == pytest.approx(0.3)
        s.event(1.3, 'end')
        graph.spin_for(0.3)  # the monitor now watches /odom and /reference
        s.step(1.3, progress=1.0, x=0.5)           # ended, P_c far from the goal
        s.step(1.4, progress=1.0, x=1.0 - d - 0.05)
        graph.spin_for(0.3)
        assert monitor.verdict is None
        s.step(1.5, progress=1.0)                  # /odom of this stamp not in yet
        graph.spin_for(0.3)
        assert monitor.verdict is None
        s.step(1.5, x=1.0 - d)
        graph.spin_until(lambda: monitor.verdict is not None, 5.0, 'the verdict')
    assert monitor.verdict == EXIT_COMPLETE
    assert '[monitor] complete at t=1.5 s' in capsys.readouterr().out


def test_monitor_completes_only_once_the_robot_is_at_rest_at_the_goal(tmp_path, capsys):
    """P_c on the goal at 0.85 m/s (Scheme 3's pass on the dense staircase), then past it and
    back, then on it still turning (0.2 rad/s), then at rest within 2 cm: complete at that step,
    and the line says when the goal was first reached."""
    graph, s, monitor = monitor_graph(tmp_path)
    d = 0.01
    with graph:
        s.event(1.0, 'end')
        graph.spin_for(0.3)
        steps = [(1.0, 1.0 - d, 0.85, 0.0),           # on the goal, driving through
                 (1.1, 1.0 - d + 0.05, 0.0, 0.0),     # 5 cm past it, momentarily still
                 (1.2, 1.0 - d, -0.3, 0.0),           # back through it
                 (1.3, 1.0 - d + 0.005, 0.0, 0.2),    # on it, turning
                 (1.4, 1.0 - d + 0.005, 0.02, 0.0),   # on it, creeping at 2 cm/s
                 (1.5, 1.0 - d + 0.005, 0.005, -0.01)]  # at rest within the tolerance
        for t, x, v, omega in steps:
            s.step(t, progress=1.0, x=x, v=v, omega=omega)
            if t < 1.5:
                graph.spin_for(0.2)
                assert monitor.verdict is None, t
        graph.spin_until(lambda: monitor.verdict is not None, 5.0, 'the verdict')
    assert monitor.verdict == EXIT_COMPLETE
    out = capsys.readouterr().out
    assert '[monitor] complete at t=1.5 s (at rest at the goal' in out
    assert 'reached the goal at t=1 s' in out


def test_monitor_judges_each_step_in_order_when_the_history_comes_in_bursts(tmp_path, capsys):
    graph, s, monitor = monitor_graph(tmp_path)
    d = 0.01
    with graph:
        s.event(1.0, 'end')
        graph.spin_for(0.3)
        xs = [0.5, 1.0 - d, 0.9, 1.0 - d]  # at the goal first at t = 1.1
        for k, x in enumerate(xs):
            s.step(1.0 + 0.1 * k, x=x)
        graph.spin_for(0.3)
        for k in range(len(xs)):
            s.step(1.0 + 0.1 * k, progress=1.0)
        graph.spin_until(lambda: monitor.verdict is not None, 5.0, 'the verdict')
    assert monitor.verdict == EXIT_COMPLETE
    assert '[monitor] complete at t=1.1 s' in capsys.readouterr().out


def test_monitor_watching_before_the_end_judges_the_steps_that_came_before_the_end_event(
        tmp_path, capsys):
    """Within WATCH_LEAD (0.5 s) of the end the monitor subscribes to /odom and /reference (no
    history).
    Steps from the end on that arrive before the end event itself are judged once it comes: the
    run completes at the first of them with P_c at the goal."""
    graph, s, monitor = monitor_graph(tmp_path)
    d = 0.01
    with graph:
        s.step(0.6)  # t - held >= duration - WATCH_LEAD (1 - 0.5 s): watched from now on
        graph.spin_until(lambda: s.odom.get_subscription_count() > 0
                         and s.reference.get_subscription_count() > 0, 5.0, 'the watch')
        graph.spin_for(0.3)
        s.step(0.9, progress=0.9, x=1.0 - d)   # at the goal, but the reference has not ended
        s.step(1.0, progress=1.0, x=0.5)
        s.step(1.1, progress=1.0, x=1.0 - d)   # ended, at the goal: complete here
        s.step(1.2, progress=1.0, x=1.0 - d)
        graph.spin_for(0.5)
        assert monitor.verdict is None  # the end event has not come: nothing judged yet
        s.event(1.0, 'end')
        graph.spin_until(lambda: monitor.verdict is not None, 5.0, 'the verdict')
    assert monitor.verdict == EXIT_COMPLETE
    assert '[monitor] complete at t=1.1 s' in capsys.readouterr().out


def test_monitor_subscribed_after_the_end_step_takes_the_history(tmp_path, capsys):
    """Steps 1.0 and 1.1 (the end, and P_c at the goal) are published before the monitor starts
    watching, so its subscription without history first sees step 1.3: once the end event says
    the end was step 1.0, it subscribes again with the history and judges 1.0, 1.1, ... in order."""
    graph, s, monitor = monitor_graph(tmp_path)
    d = 0.01
    with graph:
        for t, x in ((1.0, 0.5), (1.1, 1.0 - d)):
            s.reference.publish(_reference(t, 1.0))
            s.odom.publish(_odom(t, x))
        graph.spin_for(0.3)
        s.step(1.2, progress=1.0, x=0.5)  # its state starts the watch, after its odom went out
        graph.spin_for(0.5)
        s.step(1.3, progress=1.0, x=0.5)
        graph.spin_for(0.5)
        assert monitor.verdict is None
        s.event(1.0, 'end')
        graph.spin_until(lambda: monitor.verdict is not None, 5.0, 'the verdict')
    assert monitor.verdict == EXIT_COMPLETE
    assert '[monitor] complete at t=1.1 s' in capsys.readouterr().out


def test_monitor_reports_a_supervisor_fault(tmp_path, capsys):
    graph, s, monitor = monitor_graph(tmp_path)
    with graph:
        s.step(0.1)
        s.step(0.2, mode='fault: heading_controller did not answer', level=DiagnosticStatus.ERROR)
        graph.spin_until(lambda: monitor.verdict is not None, 5.0, 'the verdict')
    assert monitor.verdict == EXIT_FAULT
    assert 'heading_controller did not answer' in capsys.readouterr().out


def test_monitor_fails_a_run_that_does_not_settle(tmp_path, capsys):
    graph, s, monitor = monitor_graph(tmp_path)
    settle = 20.0  # scenario.settle_time of config/scenario.yaml
    with graph:
        s.event(1.0, 'end')
        graph.spin_for(0.3)
        s.step(1.0 + settle, progress=1.0 + settle, x=0.0)
        graph.spin_for(0.3)
        assert monitor.verdict is None  # t == duration + settle time: not yet
        s.step(1.001 + settle, progress=1.001 + settle, x=0.0)
        graph.spin_until(lambda: monitor.verdict is not None, 5.0, 'the verdict')
    assert monitor.verdict == EXIT_NOT_SETTLED
    assert 'not settled' in capsys.readouterr().out


def test_monitor_fails_a_run_whose_reference_stays_held(tmp_path, capsys):
    """A turn that never finishes: the reference is held from t = 0.5 s and never released, so the
    end never comes; once the hold has lasted longer than the settle time the run has failed."""
    graph, s, monitor = monitor_graph(tmp_path)
    settle = 20.0  # scenario.settle_time of config/scenario.yaml
    with graph:
        s.step(0.5, edge='corner', mode='turn')
        s.event(0.5, 'hold')
        graph.spin_until(lambda: monitor.events == ['hold'], 5.0, 'the hold')
        s.step(0.5 + settle, mode='turn')
        graph.spin_for(0.3)
        assert monitor.verdict is None  # held for exactly the settle time: not yet
        s.step(0.501 + settle, mode='turn')
        graph.spin_until(lambda: monitor.verdict is not None, 5.0, 'the verdict')
    assert monitor.verdict == EXIT_NOT_SETTLED
    assert 'held since t=0.5 s' in capsys.readouterr().out


def test_monitor_declares_a_stall_after_wall_timeout_without_a_step(tmp_path, capsys):
    graph, s, monitor = monitor_graph(tmp_path, wall_timeout=0.5, progress_period=0.1)
    with graph:
        for k in range(8):  # a step every 0.2 s: not a stall
            s.step(0.1 * k)
            graph.spin_for(0.2)
        assert monitor.verdict is None
        graph.spin_until(lambda: monitor.verdict is not None, 5.0, 'the verdict')
    assert monitor.verdict == EXIT_WALL_TIMEOUT
    out = capsys.readouterr().out
    assert '[monitor] t=0.7 s / ~1 s, mode track, switches 0' in out
    assert 'stalled: no new step for 0.5 s' in out


# --- separate processes ------------------------------------------------------------------------------
@needs_graph
def test_a_bad_value_of_a_loop_node_is_refused_before_anything_starts(tmp_path):
    """The loop nodes' values are validated with their schemas before any process starts: one
    line naming the node and the parameter, exit 2, no run directory."""
    bad = write_parameter_file(tmp_path / 'bad.yaml', {'plant': {'friction.coulomb': -1.0}})
    out = tmp_path / 'run'
    result = run_script('--trajectory', 'dense', '--scheme', '1', '--out', out, '--params-file', bad,
                        timeout=180)
    assert result.returncode == 2, result.stdout + result.stderr
    assert re.fullmatch(r"\[run\] error: parameter 'friction\.coulomb' of node 'plant': .*\n",
                        result.stderr), result.stderr
    assert not out.exists()


@needs_graph
@pytest.mark.parametrize('layout', ['composed', 'processes'])
def test_a_node_that_refuses_its_parameters_is_named_and_leaves_no_bag(tmp_path, layout):
    """A listener's value is checked by the node itself: the run names it, exit 3, no bag."""
    bad = write_parameter_file(tmp_path / 'bad.yaml', {'recorder': {'compression': 'bogus'}})
    out = tmp_path / 'run'
    result = run_script('--trajectory', 'dense', '--scheme', '1', '--out', out, '--params-file', bad,
                        '--layout', layout, timeout=180)
    assert result.returncode == 3, result.stdout + result.stderr
    assert re.search(r"recorder refused its parameters: .*compression", result.stderr), result.stderr
    assert exit_statuses(result.stdout)['recorder'] == '2'
    assert not (out / 'bag').exists()
    assert (out / 'logs' / 'recorder.log').exists()
    assert json.loads((out / 'run.json').read_text())['exit_status'] == 3


@pytest.fixture(scope='module')
def dense_scheme1(tmp_path_factory):
    """One run of `run_scenario.sh --trajectory dense --scheme 1`, shared by the checks below."""
    if _missing:
        pytest.skip(f'not in the tree yet: {", ".join(_missing)}')
    out = tmp_path_factory.mktemp('dense-scheme1') / 'run'
    started = time.monotonic()
    result = run_script('--trajectory', 'dense', '--scheme', '1', '--out', out, timeout=1500)
    result.wall = time.monotonic() - started
    result.out = out
    print(f'dense, scheme 1, multi-process: {result.wall:.1f} s of wall time')
    return result


@pytest.fixture(scope='module')
def offline_dense_scheme1():
    """The offline runner's figures of the dense staircase under Scheme 1."""
    from wmr_analysis.offline import run_metrics
    from wmr_scenario.scenario import load_scenario
    return run_metrics(load_scenario('dense', '1'))[0]


@needs_graph
@pytest.mark.timeout(1800)
def test_dense_scheme1_completes_and_every_node_exits_0(dense_scheme1):
    r = dense_scheme1
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-4000:]
    statuses = exit_statuses(r.stdout)
    assert statuses == expected_statuses(r.out / 'logs', statuses)
    assert statuses.keys() == {'recorder', 'scenario_monitor', 'loop'}  # the composed layout
    run = json.loads((r.out / 'run.json').read_text())
    assert set(NODES) <= set(run['nodes'])
    assert {run['nodes'][n]['process'] for n in NODES if n != 'scenario_monitor'} == {'loop'}
    assert run['verdict']['complete'] and run['verdict']['reason'].startswith('complete at t=')
    monitor = (r.out / 'logs' / 'scenario_monitor.log').read_text()
    assert re.search(r'^\[monitor\] complete at t=', monitor, re.M)
    assert '[monitor] t=' in r.stdout  # the progress reached the terminal
    assert (r.out / 'scenario.yaml').read_text().count('trajectory: dense') == 1


@needs_graph
@pytest.mark.timeout(1800)
def test_dense_scheme1_switches_at_every_corner_and_back(dense_scheme1):
    from wmr_trajectory.trajectories import make_trajectory
    monitor = (dense_scheme1.out / 'logs' / 'scenario_monitor.log').read_text()
    switches = int(re.search(r'complete at t=\S+ s .*switches (\d+)\)', monitor).group(1))
    corners = len(make_trajectory({'trajectory': 'dense'}).corners())
    assert switches == 2 * corners
    supervisor = (dense_scheme1.out / 'logs' / 'loop.log').read_text()
    assert supervisor.count('edge corner') == corners and supervisor.count('edge aligned') == corners


@needs_graph
@pytest.mark.timeout(1800)
def test_dense_scheme1_plant_counts_equal_the_bag(dense_scheme1):
    plant = (dense_scheme1.out / 'logs' / 'loop.log').read_text()
    m = re.search(r'published /clock (\d+), /odom (\d+), /wheel_states (\d+); command timeouts (\d+)',
                  plant)
    assert m, plant[-2000:]
    published = {'/clock': int(m.group(1)), '/odom': int(m.group(2)), '/wheel_states': int(m.group(3))}
    assert int(m.group(4)) == 0
    run = json.loads((dense_scheme1.out / 'run.json').read_text())
    assert {t: run['topics'][t]['published'] for t in published} == published
    assert {t: run['topics'][t]['recorded'] for t in published} == published
    metadata = dense_scheme1.out / 'bag' / 'metadata.yaml'
    if not metadata.exists():
        pytest.skip('no recorder: no bag to compare with')
    info = yaml.safe_load(metadata.read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count'] for t in info['topics_with_message_count']}
    assert {topic: counts.get(topic) for topic in published} == published


@needs_graph
@pytest.mark.timeout(1800)
def test_dense_scheme1_agrees_with_the_offline_runner(dense_scheme1, offline_dense_scheme1):
    from wmr_scenario.scenario import load_scenario
    monitor = (dense_scheme1.out / 'logs' / 'scenario_monitor.log').read_text()
    t_graph = float(re.search(r'complete at t=(\S+) s', monitor).group(1))
    cfg = load_scenario('dense', '1')
    assert abs(t_graph - offline_dense_scheme1['completion_time_s']) < 0.5 * cfg.period


@needs_graph
@pytest.mark.timeout(1800)
def test_dense_scheme1_bag_analysis_equals_the_offline_runner(dense_scheme1, offline_dense_scheme1):
    """`ros2 run wmr_analysis analyze BAG --json` on the recorded run gives the offline figures."""
    import json
    from wmr_analysis.metrics import METRIC_KEYS
    result = subprocess.run(['ros2', 'run', 'wmr_analysis', 'analyze', str(dense_scheme1.out / 'bag'),
                             '--json'], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    graph = json.loads(result.stdout)
    offline = offline_dense_scheme1
    for key in METRIC_KEYS:
        if isinstance(offline[key], float):
            assert graph[key] == pytest.approx(offline[key], rel=1e-9, abs=1e-12), key
        else:
            assert graph[key] == offline[key], key
    assert graph['mlf_verified'] is True


@needs_graph
@pytest.mark.timeout(600)
def test_scheme2_completes_as_separate_processes_never_switches_and_equals_offline(tmp_path):
    """Scheme 2 through run_scenario.sh on the short polyline (one 90-degree corner, where Scheme 1
    switches twice): every node exits 0, no switch, and every recorded /odom up to the verdict is
    the offline runner's, bit for bit. (The dense staircase under Scheme 2 is checked step for
    step in one process, test_graph_agreement.py, and as a recorded graph by the main job.)"""
    from wmr_scenario.offline_runner import simulate
    from wmr_scenario.scenario import load_scenario
    with ScenarioRun(tmp_path / 'run', domain_id(), scheme='2') as run:
        run.wait(600)
    assert run.returncode == 0, run.report()
    statuses = run.statuses()
    assert statuses == expected_statuses(run.out / 'logs', statuses), run.report()
    monitor = run.log('scenario_monitor')
    m = re.search(r'^\[monitor\] complete at t=([\d.]+) s .*switches (\d+)\)', monitor, re.M)
    assert m and m.group(2) == '0', monitor[-2000:]
    offline = simulate(load_scenario('polyline', '2', extra_files=[str(run.params_file)])).data
    assert offline.transitions == []
    end = round(offline.t[-1] * 1e9)  # the offline run stops at completion
    assert round(float(m.group(1)) * 1e9) == end
    expected = [(round(t * 1e9), x, y) for t, x, y in zip(offline.t, offline.x, offline.y)]
    assert [row[:3] for row in odom_sequence(run.bag) if row[0] <= end] == expected


@needs_graph
@pytest.mark.timeout(900)
def test_both_layouts_give_the_same_odom_step_by_step(tmp_path):
    """Scheme 1 on the short polyline in each layout (at once, each on its own domain): both
    complete at the same step, and their bags' /odom are the same step by step, bit for bit, and
    the offline runner's, up to the verdict."""
    from wmr_scenario.offline_runner import simulate
    from wmr_scenario.scenario import load_scenario
    domains = [domain_id()]
    while len(domains) < 2:
        domains += [d for d in [domain_id()] if d not in domains]
    runs = {layout: ScenarioRun(tmp_path / layout, domain, layout=layout)
            for layout, domain in zip(('composed', 'processes'), domains)}
    try:
        for run in runs.values():
            run.wait(600)
    finally:
        for run in runs.values():
            run.stop()
    for run in runs.values():
        assert run.returncode == 0, run.report()
    offline = simulate(load_scenario('polyline', '1', extra_files=[str(runs['composed'].params_file)])).data
    end = round(offline.t[-1] * 1e9)
    reasons = {layout: run.record()['verdict']['reason'] for layout, run in runs.items()}
    assert len(set(reasons.values())) == 1, reasons  # the same verdict line: the same step
    odom = {layout: [row for row in odom_sequence(run.bag) if row[0] <= end]
            for layout, run in runs.items()}
    assert [row[0] for row in odom['composed']] == [k * 1_000_000 for k in range(len(offline.t))]
    assert odom['composed'] == odom['processes']
    assert [row[:3] for row in odom['composed']] == [
        (round(t * 1e9), x, y) for t, x, y in zip(offline.t, offline.x, offline.y)]


@needs_graph
@pytest.mark.timeout(300)
def test_sigint_stops_every_node_and_keeps_the_bag(tmp_path):
    out = tmp_path / 'run'
    proc = subprocess.Popen(['bash', str(SCRIPT), '--trajectory', 'dense', '--scheme', '1',
                             '--out', str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=ROOT, start_new_session=True)
    log = out / 'logs' / 'scenario_monitor.log'
    deadline = time.monotonic() + 180
    while not (log.exists() and re.search(r'\[monitor\] t=[1-9]', log.read_text())):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            stdout, stderr = proc.communicate()
            pytest.fail(f'the run did not get going:\n{stdout}\n{stderr}')
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGINT)
    stopped = time.monotonic()
    stdout, stderr = proc.communicate(timeout=120)
    took = time.monotonic() - stopped
    assert took < 40, f'{took:.1f} s to stop:\n{stdout}\n{stderr}'
    assert proc.returncode == 130, stdout + stderr
    statuses = exit_statuses(stdout)
    # the monitor: 5, stopped before a verdict
    expected = expected_statuses(out / 'logs', statuses, {'scenario_monitor': '5'})
    assert statuses == expected, stdout + stderr
    assert 'stopped before a verdict' in (out / 'logs' / 'scenario_monitor.log').read_text()
    assert stderr.count('killed') == list(expected.values()).count('137'), stderr
    if 'recorder' in statuses:
        assert (out / 'bag' / 'metadata.yaml').exists()
