"""Faults with real processes (issue 5, "Faults" and "Load"): every test runs
scripts/run_scenario.sh on a short trajectory (scenario_process.SHORT_PATH: 1 m, a corner, 1 m;
about 6.4 s simulated; or STRAIGHT, 0.5 m, about 3.3 s) on a DDS domain of its own, then kills,
stalls or signals a process and checks what the rest of the graph did, the report and the bag.
docs/faults.md lists the cases.

Wall times on the shared 2-core machine: about 30 s for an unloaded lockstep run, each test 0.5-1.5
min, the file 4.5-6 min (measured; the machine is shared).
"""
from __future__ import annotations

import os
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenario_process import (NS, ROOT, Peer, ScenarioRun, alive,
                              assert_recorded_every_step, domain_id, expected_statuses,
                              odom_sequence, ros_env)

pytestmark = pytest.mark.timeout(600)
NODES = ('recorder', 'plant', 'trajectory_generator', 'position_controller', 'heading_controller',
         'scenario_monitor', 'supervisor')


# The tests that compare a run with the unloaded one need no corner: a straight 0.5 m, complete at
# about 3.3 s simulated against the short path's 6.4 s, half the CPU of a run with every node its
# own process (about 3.5 ms of CPU a step).
STRAIGHT = {'trajectory_generator': {'polyline.waypoints': [0.0, 0.0, 0.5, 0.0]}}


def finished(run: ScenarioRun, timeout: float = 300.0) -> ScenarioRun:
    run.wait(timeout)
    return run


class BusyLoad:
    """A busy-loop process on every core but one, at least one (``with BusyLoad(): ...``): CPU
    load from other processes, beside the graph's own (every node its own process: seven of them on
    the cores left)."""

    def __enter__(self):
        self.processes = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
                          for _ in range(max(1, (os.cpu_count() or 2) - 1))]
        return self

    def alive(self) -> bool:
        return all(p.poll() is None for p in self.processes)

    def __exit__(self, *exc):
        for p in self.processes:
            p.kill()
            p.wait(timeout=10)


@pytest.fixture(scope='module')
def baseline(tmp_path_factory):
    """The straight run in lockstep without added load: its /odom, the reference of the others
    (composed; both layouts give the same /odom step by step:
    test_run_scenario.py::test_both_layouts_give_the_same_odom_step_by_step)."""
    run = finished(ScenarioRun(tmp_path_factory.mktemp('baseline') / 'run', domain_id(),
                               params=STRAIGHT, layout='composed'))
    assert run.returncode == 0, run.report()
    run.odom = odom_sequence(run.bag)
    print(f'unloaded lockstep run: {run.wall:.1f} s of wall time, {len(run.odom)} steps')
    return run


# --- several graphs, load ----------------------------------------------------------------------------
def graph_node_names(domain: int, expected, timeout: float = 60.0, attempt: float = 15.0) -> list[str]:
    """The node names on ``domain``, once each of ``expected`` has been discovered (and 2 s more).

    Each attempt is a new census participant: once, under the parallel suite, one census saw none
    of a graph's nodes in 28 s while they ran (the graph itself complete and correct), so a census
    that has not seen them within ``attempt`` s gives way to a new one, until ``timeout``."""
    deadline = time.monotonic() + timeout
    seen: set[str] = set()
    while True:
        with Peer(domain, 'census') as peer:
            names = lambda: [name for name, _ in peer.node.get_node_names_and_namespaces()]
            try:
                peer.spin_until(lambda: set(expected) <= set(names()),
                                min(attempt, max(deadline - time.monotonic(), 0.1)),
                                f'{expected} on domain {domain}')
            except AssertionError:
                seen |= set(names())
                if time.monotonic() >= deadline:
                    raise AssertionError(f'{sorted(set(expected) - seen)} not seen on domain {domain} '
                                         f'within {timeout:g} s (seen: {sorted(seen)})') from None
                continue
            peer.spin_for(2.0)
            return names()


def completion_stamp(run: ScenarioRun) -> int:
    """The stamp [ns] at which the monitor declared the run complete."""
    m = re.search(r'^\[monitor\] complete at t=([\d.]+) s', run.log('scenario_monitor'), re.M)
    assert m, run.report()
    return round(float(m.group(1)) * 1e9)


def odom_until(odom: list, stamp: int) -> list:
    """The /odom rows up to ``stamp``: the steps after the verdict depend on how soon the script
    stopped the plant, not on the run."""
    rows = [row for row in odom if row[0] <= stamp]
    assert rows and rows[-1][0] == stamp, 'the step of the verdict is not in the bag'
    return rows


def test_two_graphs_at_once_on_two_domains_do_not_see_each_other(tmp_path):
    """Two run_scenario.sh at once with different ROS_DOMAIN_ID (as two test sessions): each domain
    holds one graph (one plant, one supervisor, ...), both complete, and each one's /odom is the
    offline runner's, bit for bit: no message crossed over. Composed (the isolation is the
    domain's, whatever the layout; both layouts at once on two domains:
    test_run_scenario.py::test_both_layouts_give_the_same_odom_step_by_step), on a 12 m square,
    about 15 s simulated: long enough that both graphs still run while their domains are
    counted."""
    from wmr_scenario.offline_runner import simulate
    from wmr_scenario.scenario import load_scenario
    params = {'trajectory_generator': {'polyline.waypoints': [0.0, 0.0, 3.0, 0.0, 3.0, 3.0,
                                                              0.0, 3.0, 0.0, 0.0]}}
    domains = domain_id(), domain_id()
    while domains[1] == domains[0]:
        domains = domains[0], domain_id()
    runs = [ScenarioRun(tmp_path / f'run{i}', d, params=params, layout='composed')
            for i, d in enumerate(domains)]
    try:
        for domain in domains:
            names = graph_node_names(domain, NODES)
            for node in NODES:
                assert names.count(node) == 1, (domain, names)
        for run in runs:
            run.wait(300)
    finally:
        for run in runs:
            run.stop()
    offline = simulate(load_scenario('polyline', '1', extra_files=[str(runs[0].params_file)])).data
    end = round(offline.t[-1] * 1e9)  # the offline run stops at completion
    expected = [(round(t * 1e9), x, y) for t, x, y in zip(offline.t, offline.x, offline.y)]
    for run in runs:
        assert run.returncode == 0, run.report()
        summary = run.plant_summary()
        # one command per step: the newest supervisor state before a step hands it to one
        # controller, also at a switch whose incoming controller lags behind (docs/faults.md, fix 9)
        assert summary['invalid'] == 0 and summary['duplicates'] == 0, summary
        assert_recorded_every_step(run)
        assert completion_stamp(run) == end
        assert [row[:3] for row in odom_until(odom_sequence(run.bag), end)] == expected
    print('two graphs at once: ' + ', '.join(f'{run.wall:.1f} s' for run in runs))


@pytest.mark.parametrize('layout', ['composed', 'processes'])
def test_a_second_graph_on_the_same_domain_and_namespace_is_refused(tmp_path, layout):
    """A run started in ``layout`` on a domain where another run of this machine already runs a
    graph in the same namespace refuses before anything of it starts, however slow discovery is
    (the first run's claim, ``run.claim_graph``): one line naming the domain, the namespace, the
    run that holds them and both remedies, exit 2, nothing left in its run directory. The running
    graph (composed) is unharmed: it completes with the offline runner's /odom, bit for bit. (It
    must still run when the second decides: it drives twice round a 3 m square, about 39 s
    simulated, 8 s of wall time or more at 0.2 ms a step.)"""
    from wmr_scenario.offline_runner import simulate
    from wmr_scenario.scenario import load_scenario
    square = [3.0, 0.0, 3.0, 3.0, 0.0, 3.0, 0.0, 0.0]
    params = {'trajectory_generator': {'polyline.waypoints': [0.0, 0.0] + square * 2}}
    domain = domain_id()
    with ScenarioRun(tmp_path / 'first', domain, layout='composed', params=params) as first:
        first.wait_for_sim_time(0.2)
        second = ScenarioRun(tmp_path / 'second', domain, layout=layout, params=params)
        first_ran_on = None  # whether the first ran when the second said its decision
        deadline = time.monotonic() + 120
        while second.process.poll() is None and time.monotonic() < deadline:
            if first_ran_on is None and 'a graph already runs' in second.stderr:
                first_ran_on = first.process.poll() is None
            time.sleep(0.02)
        status = second.wait(10)
        if first_ran_on is None:  # it ended before a look saw its line
            first_ran_on = first.process.poll() is None
        first.wait(300)
    assert first_ran_on, 'the first graph ended before the second decided: nothing was tested'
    assert status == 2, second.report()
    line = second.stderr.strip()
    assert len(line.splitlines()) == 1, second.stderr
    assert (f'a graph already runs on ROS_DOMAIN_ID {domain} in namespace / (the run with '
            'process id ' in line and f', run directory {first.out.resolve()} holds it)' in line
            and '--namespace' in line and 'ROS_DOMAIN_ID' in line), line
    assert not second.out.exists()
    assert first.returncode == 0, first.report()
    offline = simulate(load_scenario('polyline', '1', extra_files=[str(first.params_file)])).data
    end = round(offline.t[-1] * 1e9)  # the offline run stops at completion
    assert completion_stamp(first) == end
    expected = [(round(t * 1e9), x, y) for t, x, y in zip(offline.t, offline.x, offline.y)]
    assert [row[:3] for row in odom_until(odom_sequence(first.bag), end)] == expected


def test_a_node_of_the_graphs_names_found_by_discovery_refuses_the_run(tmp_path):
    """A node named as one of the graph's (``supervisor``) in its namespace, not started by a
    bring-up of this machine (so no claim tells of it: a node run alone, or a graph on another
    machine), is found in the discovery wait: the run refuses with one line naming the node, exit
    2, and leaves nothing in its run directory. Discovery is best effort: on a loaded machine the
    node can arrive after the 1.5 s wait (a reliable discovery sample lost in the handshake waits
    for Fast DDS's heartbeat, 3 s; seen in CI), so a run that was not refused is stopped once all
    its processes run and tried again; one of three must be refused."""
    domain = domain_id()
    started = []
    with Peer(domain, 'supervisor') as peer:
        peer.spin_for(0.2)
        for attempt in range(3):
            run = ScenarioRun(tmp_path / f'run{attempt}', domain, layout='composed')
            while run.process.poll() is None and not (run.out / 'run.json').exists():
                peer.spin_for(0.1)
            if run.process.poll() is None:  # not refused: every process runs
                run.stop()
                started.append(attempt)
                continue
            status = run.wait(10)
            break
        else:
            raise AssertionError('three runs started beside a node named supervisor')
    assert status == 2, run.report()
    line = run.stderr.strip()
    assert len(line.splitlines()) == 1, run.stderr
    assert (f'a graph already runs on ROS_DOMAIN_ID {domain} in namespace / (its nodes supervisor '
            'are there)' in line and '--namespace' in line), line
    assert not run.out.exists()
    print(f'refused at attempt {len(started) + 1}')


def test_a_plant_that_sees_another_graphs_clock_stops_its_run(tmp_path):
    """A second publisher of the plant's clock topic on its domain and namespace (a graph that
    started too close to be refused, or a stray simulator): the plant stops the run as failed with
    one line saying so, and run.json gives it as the reason."""
    from rosgraph_msgs.msg import Clock
    domain = domain_id()
    with Peer(domain, 'stray_clock') as peer:
        with ScenarioRun(tmp_path / 'run', domain, layout='composed') as run:
            run.wait_for_sim_time(0.1)
            peer.node.create_publisher(Clock, '/clock', 10)
            peer.spin_for(0.5)
            status = run.wait(120)
    assert status == 1, run.report()
    record = run.record()
    assert 'another graph runs on ROS_DOMAIN_ID' in record['verdict']['reason'], record['verdict']
    assert '2 publishers of /clock' in record['verdict']['reason']
    assert '2 publishers of /clock' in run.log('plant')
    assert (run.bag / 'metadata.yaml').exists()  # what was recorded is kept


def test_lockstep_under_cpu_load_gives_the_same_odom(tmp_path, baseline):
    """Busy loops beside the graph, every node its own process: lockstep only takes longer; the
    /odom of every step is the unloaded run's, bit for bit."""
    with BusyLoad() as load:
        run = finished(ScenarioRun(tmp_path / 'run', domain_id(), params=STRAIGHT), timeout=500)
        assert load.alive()
    assert run.returncode == 0, run.report()
    assert run.plant_summary()['command_timeouts'] == 0
    print(f'lockstep with {len(load.processes)} busy loop(s): {run.wall:.1f} s of wall time')
    end = completion_stamp(run)
    assert end == completion_stamp(baseline)
    assert odom_until(odom_sequence(run.bag), end) == odom_until(baseline.odom, end)


@pytest.mark.parametrize('node', ['position_controller', 'supervisor', 'recorder'])
def test_a_node_stopped_in_lockstep_only_delays_the_run(tmp_path, baseline, node):
    """Lockstep; at t >= 0.3 s the active controller, the supervisor or the recorder is SIGSTOPped
    (alive, its DDS participant too, but stuck) for 1 s of wall time, less than lockstep_timeout
    (5 s) by more than Fast DDS's heartbeat period (3 s, the longest a lost reliable sample waits
    to be sent again; docs/faults.md), then SIGCONT: the plant waits for it, so the run completes with the /odom of the
    unloaded run, bit for bit, no step timed out, and the bag holds every step (docs/faults.md: in
    lockstep a stuck node is safe, only slow). The recorder is waited for once it is
    ``recorder_max_lag`` steps behind: unwaited, the plant would step on for 1 s, some thousands
    of steps, beyond the recorder's history of 1000. The recorder, a process of its own in both
    layouts, in the composed one; a loop node every node its own process."""
    layout = 'composed' if node == 'recorder' else 'processes'
    with ScenarioRun(tmp_path / 'run', domain_id(), params=STRAIGHT, layout=layout) as run:
        run.wait_for_sim_time(0.3)
        pid = run.pid_of(node)
        os.kill(pid, signal.SIGSTOP)
        try:
            time.sleep(1.0)
            stopped_mid_run = run.process.poll() is None
        finally:
            os.kill(pid, signal.SIGCONT)
        run.wait(300)
    assert stopped_mid_run, 'the run ended while the node was stopped'
    assert run.returncode == 0, run.report()
    summary = run.plant_summary()
    assert summary['command_timeouts'] == 0 and summary['supervisor_missing'] == 0, summary
    assert_recorded_every_step(run)
    end = completion_stamp(run)
    assert end == completion_stamp(baseline)
    assert odom_until(odom_sequence(run.bag), end) == odom_until(baseline.odom, end)
    print(f'{node} stopped 2 s in lockstep: {run.wall:.1f} s of wall time against '
          f'{baseline.wall:.1f} s unstopped')


def test_real_time_under_cpu_load_counts_deadline_misses_and_keeps_running(tmp_path):
    """Real time at 1x (a step every 1 ms of wall time) with busy loops beside: the plant misses
    deadlines (it holds the previous torque, then zero after command_timeout), counts them in its
    shutdown summary, never runs ahead of the wall clock, and keeps stepping until it is stopped."""
    with BusyLoad():
        # the fail-safe off: this measures the misses of a loop that cannot hold 1 kHz here (with
        # it on, the plant stops the robot once 200 go by in a row: test_a_starved_...)
        with ScenarioRun(tmp_path / 'run', domain_id(), args=('--realtime-factor', '1.0'),
                         params={'plant': {'failsafe.max_consecutive_misses': 0}}) as run:
            run.wait_for_sim_time(1.0)
            first = run.sim_time()
            run.wait_until(lambda: run.sim_time() >= first + 0.5, 120, 'simulated time going on')
            os.kill(run.pid, signal.SIGINT)
            run.wait(120)
    assert run.returncode == 130, run.report()
    statuses = run.statuses()
    assert statuses == expected_statuses(run.out / 'logs', statuses, {'scenario_monitor': '5'}), \
        run.report()
    summary = run.plant_summary()
    # the monitor prints t to 0.1 s: when it printed first + 0.5 the plant was at least 0.05 s short
    assert summary['steps'] >= round((first + 0.45) * 1000)
    assert summary['deadline_misses'] > 0
    wall = float(re.search(r'stepping wall ([\d.]+) s', run.log('plant')).group(1))
    print(f'real time 1x under load: {summary["steps"]} steps in {wall:.1f} s, deadline misses '
          f'{summary["deadline_misses"]}, invalid {summary["reasons"]}')
    assert summary['steps'] - 1 <= wall * 1000 * 1.0 * 1.01 + 2, 'ran ahead of the wall clock'
    assert_recorded_every_step(run)


# --- a process killed, stopped or starved ----------------------------------------------------------
# The robot (config/robot.yaml) and what "at rest" means (config/scenario.yaml): the contract the
# fail-safe is judged by, not the plant's own output.
MASS, INERTIA, D = 5.0, 0.01, 0.01
REST_SPEED, REST_RATE = 0.01, 0.05
LOG_LINE = r'^\[(?:INFO|WARN|ERROR)\] \[(?P<t>\d+\.\d+)\] \[{node}\]: {text}'


def kinetic_energy(v: float, omega: float) -> float:
    """Of the platform: P_c moves at v along the heading and d omega across it."""
    return 0.5 * MASS * (v * v + (D * omega) ** 2) + 0.5 * INERTIA * omega * omega


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


def logged_at(run: ScenarioRun, node: str, text: str) -> float | None:
    """The wall time (s since the epoch) of ``node``'s first log line matching ``text``."""
    m = re.search(LOG_LINE.format(node=node, text=text), run.log(node), re.M)
    return float(m.group('t')) if m else None


def applied_torques(bag) -> dict[int, tuple]:
    """Step k -> the torque the plant applied over [t_k, t_k+1) (the effort of /wheel_states k+1)."""
    from wmr_bag import reader as bag_reader
    return {stamp_ns(m.message) // 1_000_000 - 1: tuple(m.message.effort)
            for m in bag_reader.iter_messages(str(bag), ['/wheel_states'])}


def assert_stopped_without_torque(run: ScenarioRun, zero_from: int, rest: bool = True) -> list:
    """From step ``zero_from`` to the end: zero torque, the kinetic energy never rising (friction
    only takes it out), the state finite and (``rest``) the robot at rest at the end. The odom
    rows."""
    applied = applied_torques(run.bag)
    last_step = max(applied)
    assert zero_from <= last_step, (zero_from, last_step)
    assert all(applied[k] == (0.0, 0.0) for k in range(zero_from, last_step + 1))
    odom = odom_sequence(run.bag)
    assert all(all(map(math.isfinite, row[1:])) for row in odom), 'a state that is not finite'
    energy = [kinetic_energy(row[5], row[6]) for row in odom[zero_from:]]
    assert all(b <= a * (1 + 1e-9) + 1e-15 for a, b in zip(energy, energy[1:])), \
        'energy rose without torque'
    v, omega = odom[-1][5], odom[-1][6]
    assert not rest or (abs(v) < REST_SPEED and abs(omega) < REST_RATE), (v, omega)
    print(f'zero torque from step {zero_from} to {last_step}: E {energy[0]:.3g} J -> '
          f'{energy[-1]:.3g} J (v {v:.2g} m/s, omega {omega:.2g} rad/s); final pose '
          f'({odom[-1][1]:.3f}, {odom[-1][2]:.3f})')
    return odom


def test_controller_killed_mid_turn_robot_stops_supervisor_faults_run_fails(tmp_path):
    """Real time at 0.5x; the heading controller is SIGKILLed while the robot turns on the spot.
    The bring-up sees the process exit (it polls every 50 ms) and says so on /graph_events; the
    supervisor enters its fault mode naming the controller soon after the kill, the plant
    applies zero torque (at the latest command_timeout, 20 ms simulated here, after the last
    command) and friction brings the robot to rest; then the plant ends the run as failed. The
    run ends within seconds of the kill (not at the DDS lease), the recorder records all of it,
    and run_scenario.sh exits 1 naming the controller and the fault."""
    from wmr_bag import reader as bag_reader
    with ScenarioRun(tmp_path / 'run', domain_id(), args=('--realtime-factor', FACTOR),
                     params={'plant': {'command_timeout': TIMEOUT_STEPS * 0.001,
                                       # this test is about the kill, not a loop stalled by the
                                       # machine's load (which this limit would stop)
                                       'failsafe.max_consecutive_misses': 2000}}) as run:
        with Peer(run.domain, 'speedometer') as peer:  # the robot's speed, live from /odom
            from nav_msgs.msg import Odometry
            from rclpy.qos import QoSProfile, ReliabilityPolicy
            latest = []
            newest = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
            peer.node.create_subscription(
                Odometry, '/odom', lambda m: latest.append((m.pose.pose, m.twist.twist)), newest)

            def turning_on_the_spot():  # at the corner (1, 0), nearly still, turning, as /odom
                # says it; or the supervisor in its turn mode, as the monitor prints it (a loaded
                # machine may let the peer's best-effort /odom miss the turn's few wall seconds)
                for _ in range(5):
                    peer.executor.spin_once(timeout_sec=0.005)
                if not latest:
                    return run.progress()[1] == 'turn'
                pose, twist = latest[-1]
                if run.progress()[1] == 'turn' and abs(twist.linear.x) < 0.1:
                    return True
                return (pose.position.x > 0.9 and pose.position.y < 0.2
                        and abs(twist.linear.x) < 0.1 and abs(twist.angular.z) > 0.5)
            run.wait_until(turning_on_the_spot, 240, 'the turn on the spot')
        killed_at = time.time()
        run.kill('heading_controller')
        run.wait(180)
        took = time.time() - killed_at
    assert run.returncode == 1, run.report()
    statuses = run.statuses()
    assert (statuses['heading_controller'], statuses['supervisor'], statuses['plant']) == (
        '137', '1', '1'), run.report()
    assert statuses['scenario_monitor'] in ('1', '5'), run.report()  # its verdict, or stopped first
    assert all(statuses[n] == '0' for n in ('recorder', 'position_controller',
                                            'trajectory_generator')), run.report()
    assert ('heading_controller stopped during the run (status 137 (killed by SIGKILL))'
            in run.stderr)
    fault = re.search(r'fault: (.*heading_controller.*) -- no further switching', run.log('supervisor'))
    assert fault, run.log('supervisor')
    assert 'graph_events' in fault.group(1)
    faulted = logged_at(run, 'supervisor', r'fault: .*heading_controller')
    detected = faulted - killed_at
    record = run.record()
    told = record['processes']['heading_controller']['exit_told_at']
    ended = record['ended_at'] - killed_at
    assert 'heading_controller gone' in record['verdict']['reason'], record['verdict']
    print(f'kill -> exit told {told - killed_at:.3f} s, -> supervisor fault {detected:.3f} s, -> end '
          f'of run {ended:.2f} s, -> run_scenario.sh exit {took:.1f} s; fault: {fault.group(1)}; '
          f'{record["verdict"]["reason"]}')
    # from the exit (the kernel's SIGCHLD, once the killed process is torn down: 1-110 ms in
    # these runs, about 1 s now and then on this machine) to the supervisor's fault: 2-40 ms and
    # 1.0-2.5 s to the end of the run on a machine at load 5-10 (docs/faults.md). The bounds here
    # are wall time on a machine that also runs the other tests (6.3 s to the end seen there):
    # they leave that room and still fail the DDS lease's 21.6-22.8 s that graph_events replaces
    assert faulted - told < 3.0, f'{faulted - told:.3f} s from the exit to the supervisor\'s fault'
    assert ended < 15.0, f'{ended:.2f} s from the kill to the end of the run'

    # the recorder kept recording: every step, finalized, the fault states in it
    assert_recorded_every_step(run)
    states = [(m.message.header.stamp, m.message.status[0]) for m in
              bag_reader.iter_messages(str(run.bag), ['/supervisor/state'])]
    errors = [s for _, s in states if s.level in (2, b'\x02')]
    assert errors and all('heading_controller' in s.message for s in errors)
    assert states[-1][1].level in (2, b'\x02')

    # the torques: zero from command_timeout after the last command at the latest, to the end;
    # friction takes the kinetic energy out until the robot is at rest
    commands = [stamp_ns(m.message) for m in bag_reader.iter_messages(str(run.bag), ['/wheel_torque_cmd'])]
    last_command = max(commands) // 1_000_000
    odom = assert_stopped_without_torque(run, last_command + TIMEOUT_STEPS + 1)
    assert kinetic_energy(odom[last_command][5], odom[last_command][6]) > 1e-3, \
        f'the robot was not moving when the controller died: {odom[last_command]}'


# The plant's command_timeout in the controller-kill run [steps of 1 ms], and its real-time factor
TIMEOUT_STEPS = 20
FACTOR = '0.5'


def test_supervisor_killed_plant_steps_on_and_the_run_fails_clearly(tmp_path):
    """Lockstep; the supervisor is SIGKILLed at t >= 0.3 s, once the recorder records its state.
    /graph_events tells the plant within a few steps: it stops waiting for the supervisor's state
    (lockstep_timeout 5 s is never waited out), paces itself at real time 1x, applies no torque from
    the supervisor's last state plus command_timeout (50 ms here) on, and ends the run 1 s of wall
    time after the zero torque began (lockstep: the coast that follows is the plant's free motion).
    The run ends within seconds of the kill, failed (1), naming the supervisor; the monitor, without
    supervisor states, has no verdict (5)."""
    from wmr_bag import reader as bag_reader
    timeout = 0.05
    with ScenarioRun(tmp_path / 'run', domain_id(), params={'plant': {'command_timeout': timeout}},
                     ) as run:
        run.wait_for_sim_time(0.3)
        # the recorder subscribes to a topic once it sees its publisher (every 0.1 s of wall time)
        # and gets its history then: a supervisor killed before that leaves no state in the bag;
        # and the bring-up, which sees the publisher in its own time, treats a node that stops
        # before it has as a failed start-up (the run ends at once, not by the plant)
        run.wait_until(lambda: "subscribed to '/supervisor/state'" in run.log('recorder')
                       and '[run] stepping: ' in run.stdout, 60,
                       "the recorder's subscription to /supervisor/state, and the bring-up's")
        time.sleep(0.2)  # the recorder's history delivered
        killed_at = time.time()
        run.kill('supervisor')
        run.wait(300)
    assert run.returncode == 1, run.report()
    statuses = run.statuses()
    assert (statuses.pop('supervisor'), statuses.pop('plant')) == ('137', '1'), run.report()
    assert statuses == expected_statuses(run.out / 'logs', statuses, {'scenario_monitor': '5'}), \
        run.report()
    assert 'supervisor stopped during the run (status 137 (killed by SIGKILL))' in run.stderr
    record = run.record()
    ended = record['ended_at'] - killed_at
    assert 'supervisor gone' in record['verdict']['reason'], record['verdict']
    summary = run.plant_summary()
    assert summary['command_timeouts'] == 0 and summary['supervisor_missing'] == 0, summary
    last_state = max(stamp_ns(m.message) for m in
                     bag_reader.iter_messages(str(run.bag), ['/supervisor/state']))
    since = round(record['plant']['failsafe_since_s'] * 1e9)
    steps = (since - last_state) // 1_000_000
    detected = logged_at(run, 'plant', r'graph_events: supervisor gone') - killed_at
    print(f'supervisor killed: seen by the plant {detected:.3f} s after the kill, {steps} steps '
          f'after its last state (t = {last_state * 1e-9:.3f} s); the run ended {ended:.2f} s after '
          f'the kill; {record["verdict"]["reason"]}')
    assert steps <= 5 + 2, steps
    # wall time, with the room a machine running the other tests needs (the end comes 1 s of wall
    # time after the zero torque; 1.7-1.8 s after the kill on a quiet machine, docs/faults.md)
    assert ended < 10.0, f'{ended:.2f} s from the kill to the end of the run'
    # no torque over any step from the supervisor's last state plus command_timeout on; the last
    # state or two the killed supervisor sent can reach the plant and not the recorder (seen once:
    # the bag's last state a step before the plant's), hence 2 steps' leeway
    zero_from = (last_state + round(timeout * 1e9)) // 1_000_000 + 2
    assert_stopped_without_torque(run, zero_from, rest=False)
    assert_recorded_every_step(run)


@pytest.mark.parametrize('layout', ['composed', 'processes'])
def test_a_starved_real_time_loop_stops_the_robot_at_rest(tmp_path, layout):
    """Real time at 0.5x; once the robot runs along the first leg, the process that holds the plant
    (composed: the whole loop) is stopped (SIGSTOP) for 0.5 s of wall time, then continued: 250
    periods missed at once, more than failsafe.max_consecutive_misses (200). The plant applies zero
    torque from then on; the state stays finite, the energy never rises, and once the robot is at
    rest the plant ends the run as failed with one line saying why."""
    with ScenarioRun(tmp_path / 'run', domain_id(), layout=layout,
                     args=('--realtime-factor', '0.5')) as run:
        run.wait_for_sim_time(0.5)
        pid = run.pid_of('plant')
        os.kill(pid, signal.SIGSTOP)
        time.sleep(0.5)
        os.kill(pid, signal.SIGCONT)
        continued = time.time()
        run.wait(180)
    assert run.returncode == 1, run.report()
    record = run.record()
    reason = record['verdict']['reason']
    assert 'deadlines missed in a row' in reason and 'at rest' in reason, record['verdict']
    assert reason in run.log('plant')
    ended = record['ended_at'] - continued
    since = round(record['plant']['failsafe_since_s'] * 1e9) // 1_000_000
    print(f'{layout}: starved 0.5 s; fail-safe from step {since}; the run ended {ended:.2f} s '
          f'after SIGCONT; {reason}')
    assert_stopped_without_torque(run, since)
    assert_recorded_every_step(run)


@pytest.mark.parametrize('node', ['position_controller', 'supervisor'])
def test_a_stopped_node_in_real_time_stops_the_robot(tmp_path, node):
    """Real time at 0.5x, every node its own process; on the first leg the active controller, or the
    supervisor, is stopped (SIGSTOP: alive, its DDS participant too, but stuck). A controller
    stopped: no command reaches the plant, which holds the torque for command_timeout (0.1 s) and
    then applies zero. The supervisor stopped: the controller receives no new state and stops
    commanding after supervisor_timeout (0.5 s simulated), then the same. Either way more than
    failsafe.max_consecutive_misses (200) steps go without a command, the plant's fail-safe
    holds zero torque until the robot is at rest and ends the run as failed."""
    with ScenarioRun(tmp_path / 'run', domain_id(), args=('--realtime-factor', '0.5')) as run:
        run.wait_for_sim_time(0.5)
        pid = run.pid_of(node)
        stopped_at = time.time()
        os.kill(pid, signal.SIGSTOP)
        try:
            run.wait_until(lambda: 'fail-safe at' in run.log('plant'), 120, "the plant's fail-safe")
            failsafe_at = logged_at(run, 'plant', r'fail-safe at') - stopped_at
        finally:
            os.kill(pid, signal.SIGCONT)  # let it stop when the bring-up says so
        run.wait(180)
    assert run.returncode == 1, run.report()
    record = run.record()
    reason = record['verdict']['reason']
    # no command for 200 steps, or the plant's loop blocked that long (its reliable publishes to
    # the stuck reader: seen with the supervisor stopped)
    assert 'deadlines missed in a row' in reason and 'at rest' in reason, reason
    statuses = run.statuses()
    assert statuses['plant'] == '1', run.report()
    since = round(record['plant']['failsafe_since_s'] * 1e9) // 1_000_000
    ended = record['ended_at'] - stopped_at
    print(f'{node} stopped at t >= 0.5 s: fail-safe from step {since} ({failsafe_at:.2f} s of wall '
          f'time after SIGSTOP), the run ended {ended:.2f} s after it; {reason}')
    # (the last command in the bag says nothing here: one the stopped process was sending goes
    # out after its SIGCONT, unheeded)
    assert_stopped_without_torque(run, since)
    assert_recorded_every_step(run)


@pytest.mark.parametrize('layout', ['composed', 'processes'])
def test_plant_killed_every_node_is_told_at_once(tmp_path, layout):
    """Lockstep; the process holding the plant (composed: the whole loop) is SIGKILLed at t = 0.3 s.
    /graph_events names it (and, composed, every node of the loop) at once, as a
    node that subscribes late also gets it (latched); the run ends at once, failed, naming it."""
    from diagnostic_msgs.msg import DiagnosticArray
    from wmr_common.codec import decode_graph_events
    from wmr_common.node_support import LATCHED_QOS
    with ScenarioRun(tmp_path / 'run', domain_id(), layout=layout) as run:
        with Peer(run.domain, 'listener') as peer:
            events = []
            peer.node.create_subscription(DiagnosticArray, '/graph_events',
                                          lambda m: events.append((time.time(), m)), LATCHED_QOS)
            run.wait_for_sim_time(0.3)
            peer.spin_for(0.5)
            killed_at = time.time()
            run.kill('plant')
            peer.spin_until(lambda: events, 5.0, 'graph_events')
            seen = events[0][0] - killed_at
            gone = {g.node: g for g in decode_graph_events(events[0][1])}
        run.wait(120)
    assert run.returncode == 1, run.report()
    process = 'loop' if layout == 'composed' else 'plant'
    assert f'{process} stopped before the end of the run (status 137 (killed by SIGKILL))' in run.stderr
    expected = ({'plant', 'trajectory_generator', 'position_controller', 'heading_controller',
                 'supervisor'} if layout == 'composed' else {'plant'})
    assert set(gone) == expected, gone
    assert all(g.exit_status == 137 and g.process == process and g.loop for g in gone.values())
    told = {n: logged_at(run, n, r'graph_events: plant gone') for n in
            ('supervisor', 'position_controller', 'heading_controller')} if layout == 'processes' else {}
    print(f'{layout}: plant killed, /graph_events seen {seen:.3f} s later; ' + ', '.join(
        f'{n} {t - killed_at:.3f} s' if t else f'{n} stopped first' for n, t in told.items()))
    # 0.034-0.057 s on a quiet machine (docs/faults.md); a machine running the other tests stalls
    # a process for a second now and then (1.0-1.2 s seen there), and the DDS lease took 20 s
    assert seen < 3.0, f'{seen:.3f} s from the kill to /graph_events'
    assert all(t - killed_at < 3.0 for t in told.values() if t), {
        n: t - killed_at for n, t in told.items() if t}


def killed_run(tmp_path, node: str, at: float, **kwargs) -> ScenarioRun:
    """A lockstep run (``kwargs`` to :class:`ScenarioRun`) whose ``node`` is SIGKILLed once the sim
    time reaches ``at``: it fails (1) naming the node; the node's status is 137, the monitor's 5
    (stopped before a verdict), every other node's 0."""
    with ScenarioRun(tmp_path / 'run', domain_id(), **kwargs) as run:
        run.wait_for_sim_time(at)
        run.kill(node)
        run.wait(300)
    assert run.returncode == 1, run.report()
    statuses = run.statuses()
    assert statuses.pop(node) == '137', run.report()
    assert statuses == expected_statuses(run.out / 'logs', statuses, {'scenario_monitor': '5'}), \
        run.report()
    assert f'{node} stopped before the end of the run (status 137 (killed by SIGKILL))' in run.stderr
    return run


def test_recorder_killed_its_complete_chunks_are_recovered(tmp_path, baseline):
    """The recorder (16 KiB chunks) is SIGKILLed at t = 1 s; with --fault-grace 0 the run ends at
    once, failed, naming the recorder (without it, the graph would run on: the recorder is not in
    the control loop). The bag -- no summary, no metadata.yaml -- gives back every complete chunk:
    an unbroken prefix of each topic, /odom equal to the unloaded run's, readable by rosbags."""
    from rosbags.highlevel import AnyReader

    from wmr_bag import reader as bag_reader
    from wmr_bag import recovery
    run = killed_run(tmp_path, 'recorder', 1.0, params={'recorder': {'chunk_size': 16384}, **STRAIGHT},
                     args=('--fault-grace', '0'), layout='composed')
    assert sorted(os.listdir(run.bag)) == ['bag_0.mcap']
    with pytest.raises(bag_reader.BagReadError, match='wmr_bag.recovery'):
        list(bag_reader.iter_raw(str(run.bag)))
    report = recovery.recover(str(run.bag / 'bag_0.mcap'), str(tmp_path / 'recovered'))
    assert not report.complete and report.message_count > 0
    odom = odom_sequence(tmp_path / 'recovered')
    print(f'recorder killed at t >= 1 s: recovered {report.message_count} messages, /odom '
          f'{len(odom)}; {report.stopped}')
    assert len(odom) >= 200, report.counts
    assert odom == baseline.odom[:len(odom)]  # a prefix, none missing, bit for bit
    for topic in ('/clock', '/wheel_states', '/supervisor/state', '/reference'):
        assert next(bag_reader.iter_raw(str(tmp_path / 'recovered'), [topic]), None), topic
    with AnyReader([tmp_path / 'recovered']) as reader:  # readable by others too
        assert {c.topic: c.msgcount for c in reader.connections if c.msgcount} == {
            t: n for t, n in report.counts.items() if n}


# --- SIGINT to the script ----------------------------------------------------------------------------
@pytest.mark.parametrize('delay', [0.05, 0.3, 0.8])
@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT], ids=['SIGTERM', 'SIGINT'])
def test_a_node_stopped_while_it_starts_ends_without_a_traceback(tmp_path, sig, delay):
    """A node process still starting (importing its modules: run_scenario.sh's SIGTERM when another
    node has just refused its parameters, or a user's Ctrl-C on a node started by hand, which
    reaches the whole process group) ends at once by the signal and prints nothing -- no
    KeyboardInterrupt traceback -- and one already spinning stops cleanly (status 0). A Ctrl-C
    before the node's own code runs (the script's first fraction of a second) is ignored: the
    node starts, and the next Ctrl-C stops it."""
    process = subprocess.Popen(['bash', str(ROOT / 'scripts' / 'run_plant.sh')],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=ros_env(domain_id()), start_new_session=True)
    time.sleep(delay)
    os.killpg(process.pid, sig)
    try:
        out, err = process.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        assert sig == signal.SIGINT, 'still running 10 s after SIGTERM'
        os.killpg(process.pid, sig)  # the user's second Ctrl-C
        out, err = process.communicate(timeout=30)
    assert process.returncode in (0, -sig), (process.returncode, out, err)
    assert 'Traceback' not in out + err, out + err


def test_sigint_mid_run_every_node_exits_0_within_5_s_and_the_bag_opens(tmp_path):
    """SIGINT to run_scenario.sh at t = 0.5 s: it signals the plant, then the other nodes, then the
    recorder; each exits within 5 s of its signal with status 0 (the monitor: 5, no verdict), and
    the bag is finalized and opens with rosbags, holding every step the plant published."""
    from rosbags.highlevel import AnyReader
    with ScenarioRun(tmp_path / 'run', domain_id()) as run:
        run.wait_for_sim_time(0.5)
        pids = run.node_pids()
        assert set(pids) == set(NODES), pids
        os.kill(run.pid, signal.SIGINT)
        signalled = time.monotonic()
        exits = {}
        while len(exits) < len(pids) and time.monotonic() - signalled < 60:
            for name, pid in pids.items():
                if name not in exits and not alive(pid):
                    exits[name] = time.monotonic() - signalled
            time.sleep(0.02)
        run.wait(60)
    assert run.returncode == 130, run.report()
    statuses = run.statuses()
    expected = expected_statuses(run.out / 'logs', statuses, {'scenario_monitor': '5'})
    assert statuses == expected, run.report()
    hung = {n for n, status in expected.items() if status == '137'}  # killed at 5 s (docs/faults.md)
    assert run.stderr.count('killed') == len(hung), run.report()
    # each group gets SIGINT once the one before has exited: plant, the others, the recorder
    others = [n for n in NODES if n not in ('plant', 'recorder')]
    took = {'plant': exits['plant']}
    took.update({n: exits[n] - exits['plant'] for n in others})
    took['recorder'] = exits['recorder'] - max(exits[n] for n in others)
    print('seconds from its SIGINT to its exit: ' + ', '.join(f'{n} {t:.2f}' for n, t in took.items()))
    assert max(t for n, t in took.items() if n not in hung) < 5.0, took
    assert all(took[n] < 6.0 for n in hung), took  # killed at 5 s
    assert_recorded_every_step(run)
    with AnyReader([run.bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts['/odom'] == run.plant_summary()['odom'] > 400
