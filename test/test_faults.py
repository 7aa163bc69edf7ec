"""Faults with real processes (issue 5, "Faults" and "Load"): every test runs
scripts/run_scenario.sh on a short trajectory (scenario_process.SHORT_PATH: 1 m, a corner, 1 m;
about 4 s simulated) on a DDS domain of its own, then kills, stalls or signals a process and
checks what the rest of the graph did, the report and the bag. docs/faults.md lists the cases.

Wall times on the shared 2-core machine: about 30 s for an unloaded lockstep run, each test 0.5-1.5
min, the file 4.5-6 min (measured; the machine is shared).
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenario_process import (NS, ROOT, Peer, ScenarioRun, alive,  # noqa: E402
                              assert_recorded_every_step, domain_id, expected_statuses,
                              odom_sequence, ros_env)

pytestmark = pytest.mark.timeout(600)
NODES = ('recorder', 'plant', 'trajectory_generator', 'position_controller', 'heading_controller',
         'scenario_monitor', 'supervisor')


def finished(run: ScenarioRun, timeout: float = 300.0) -> ScenarioRun:
    run.wait(timeout)
    return run


class BusyLoad:
    """One busy-loop process per core (``with BusyLoad(): ...``): CPU load from other processes."""

    def __enter__(self):
        self.processes = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
                          for _ in range(os.cpu_count() or 2)]
        return self

    def alive(self) -> bool:
        return all(p.poll() is None for p in self.processes)

    def __exit__(self, *exc):
        for p in self.processes:
            p.kill()
            p.wait(timeout=10)


@pytest.fixture(scope='module')
def baseline(tmp_path_factory):
    """The short run in lockstep without added load: its /odom, the reference of the others."""
    run = finished(ScenarioRun(tmp_path_factory.mktemp('baseline') / 'run', domain_id()))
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
            names = lambda: [name for name, _ in peer.node.get_node_names_and_namespaces()]  # noqa: E731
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
    offline runner's, bit for bit: no message crossed over. (A 6 m polyline, about 8 s simulated:
    long enough that both graphs still run while their domains are counted.)"""
    from wmr_analysis.offline_runner import simulate
    from wmr_analysis.scenario import load_scenario
    params = {'trajectory_generator': {'polyline.waypoints': [0.0, 0.0, 3.0, 0.0, 3.0, 3.0]}}
    domains = domain_id(), domain_id()
    while domains[1] == domains[0]:
        domains = domains[0], domain_id()
    runs = [ScenarioRun(tmp_path / f'run{i}', d, params=params) for i, d in enumerate(domains)]
    try:
        for domain in domains:
            names = graph_node_names(domain, [n for n in NODES if n != 'recorder'])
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


def test_lockstep_under_cpu_load_gives_the_same_odom(tmp_path, baseline):
    """A busy loop per core beside the graph: lockstep only takes longer; the /odom of every step
    is the unloaded run's, bit for bit."""
    with BusyLoad() as load:
        run = finished(ScenarioRun(tmp_path / 'run', domain_id()), timeout=500)
        assert load.alive()
    assert run.returncode == 0, run.report()
    assert run.plant_summary()['command_timeouts'] == 0
    print(f'lockstep with a busy loop per core: {run.wall:.1f} s of wall time')
    end = completion_stamp(run)
    assert end == completion_stamp(baseline)
    assert odom_until(odom_sequence(run.bag), end) == odom_until(baseline.odom, end)


def test_real_time_under_cpu_load_counts_deadline_misses_and_keeps_running(tmp_path):
    """Real time at 1x (a step every 1 ms of wall time) with a busy loop per core: the plant misses
    deadlines (it holds the previous torque, then zero after command_timeout), counts them in its
    shutdown summary, never runs ahead of the wall clock, and keeps stepping until it is stopped."""
    with BusyLoad():
        with ScenarioRun(tmp_path / 'run', domain_id(), args=('--realtime-factor', '1.0')) as run:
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


# --- a process killed --------------------------------------------------------------------------------
def test_controller_killed_mid_turn_robot_stops_supervisor_faults_run_fails(tmp_path):
    """Real time at 0.1x; the heading controller is SIGKILLed while the robot turns on the spot.
    The plant holds the last torque for command_timeout (20 ms simulated here), then applies zero
    torque and friction brings the robot to rest; the supervisor sees the controller's enable
    service vanish when DDS drops the dead participant (its lease, about 20 s of wall time) and
    enters its fault mode, published at level ERROR; the recorder records all of it; the monitor
    reports the fault and run_scenario.sh exits 1 naming the controller and the fault."""
    from wmr_bag import reader as bag_reader
    with ScenarioRun(tmp_path / 'run', domain_id(), args=('--realtime-factor', '0.1'),
                     params={'plant': {'command_timeout': TIMEOUT_STEPS * 0.001}}) as run:
        with Peer(run.domain, 'speedometer') as peer:  # the robot's speed, live from /odom
            from nav_msgs.msg import Odometry
            from rclpy.qos import qos_profile_sensor_data
            latest = []
            peer.node.create_subscription(Odometry, '/odom', lambda m: latest.append(m.twist.twist),
                                          qos_profile_sensor_data)

            def turning_on_the_spot():
                peer.executor.spin_once(timeout_sec=0.05)
                return (run.progress()[1] == 'turn' and latest and abs(latest[-1].linear.x) < 0.03
                        and abs(latest[-1].angular.z) > 0.2)
            run.wait_until(turning_on_the_spot, 240, 'the turn on the spot')
        run.kill('heading_controller')
        killed_at = time.monotonic()
        run.wait(180)
        took = time.monotonic() - killed_at
    assert run.returncode == 1, run.report()
    statuses = run.statuses()
    assert (statuses['heading_controller'], statuses['supervisor'], statuses['scenario_monitor']) == (
        '137', '1', '1'), run.report()
    assert all(statuses[n] == '0' for n in ('plant', 'recorder', 'position_controller',
                                            'trajectory_generator')), run.report()
    assert ('heading_controller stopped during the run (status 137 (killed by SIGKILL))'
            in run.stderr)
    assert 'scenario_monitor: the supervisor reported a fault' in run.stderr
    fault = re.search(r'fault: (.*heading_controller.*) -- no further switching', run.log('supervisor'))
    assert fault, run.log('supervisor')
    assert fault.group(1) in run.stderr  # the report quotes it
    assert took < 60, f'{took:.0f} s from the kill to the end of the run'
    print(f'kill -> end of run: {took:.1f} s; fault: {fault.group(1)}')

    # the recorder kept recording: every step, finalized, the fault states in it
    assert_recorded_every_step(run)
    states = [(m.message.header.stamp, m.message.status[0]) for m in
              bag_reader.iter_messages(str(run.bag), ['/supervisor/state'])]
    errors = [s for _, s in states if s.level in (2, b'\x02')]
    assert errors and all('heading_controller' in s.message for s in errors)
    assert states[-1][1].level in (2, b'\x02')

    # the torques: held for command_timeout after the last command, then zero to the end; friction
    # takes the kinetic energy out until the robot is at rest
    commands = [stamp_ns(m.message) for m in bag_reader.iter_messages(str(run.bag), ['/wheel_torque_cmd'])]
    applied = {stamp_ns(m.message) // 1_000_000 - 1: tuple(m.message.effort)  # over [t_k, t_k+1)
               for m in bag_reader.iter_messages(str(run.bag), ['/wheel_states'])}
    last_command = max(commands) // 1_000_000
    last_step = max(applied)
    zero_from = last_command + TIMEOUT_STEPS + 1
    print(f'last command at step {last_command}, zero torque from step {zero_from} to {last_step}')
    assert last_step - zero_from > 300, 'the run ended too soon after the kill to see the robot stop'
    assert all(applied[k] == (0.0, 0.0) for k in range(zero_from, last_step + 1))
    odom = odom_sequence(run.bag)
    energy = [kinetic_energy(row[5], row[6]) for row in odom[zero_from:]]
    assert energy[0] > 1e-3, f'the robot was not moving when the controller died: {odom[last_command]}'
    assert all(b <= a * (1 + 1e-9) + 1e-15 for a, b in zip(energy, energy[1:])), 'energy rose without torque'
    v, omega = odom[-1][5], odom[-1][6]
    print(f'at zero torque: E = {energy[0]:.3g} J (v {odom[zero_from][5]:.3g} m/s, omega '
          f'{odom[zero_from][6]:.3g} rad/s); at the end E = {energy[-1]:.3g} J (v {v:.2g}, omega {omega:.2g})')
    assert abs(v) < 1e-3 and abs(omega) < 1e-3, (v, omega)


# The plant's command_timeout in the controller-kill run [steps of 1 ms]; and the robot (config/robot.yaml)
TIMEOUT_STEPS = 20
MASS, INERTIA, D = 5.0, 0.01, 0.01


def kinetic_energy(v: float, omega: float) -> float:
    """Of the platform: P_c moves at v along the heading and d omega across it."""
    return 0.5 * MASS * (v * v + (D * omega) ** 2) + 0.5 * INERTIA * omega * omega


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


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


def test_supervisor_killed_plant_steps_on_and_the_run_fails_clearly(tmp_path):
    """Lockstep; the supervisor is SIGKILLed. The plant does not wait for its state forever: each
    step proceeds after lockstep_timeout (1.5 s here) with the controller's command (the newest
    state it saw named it), counted as a supervisor-missing step. No supervisor state means no
    verdict from the monitor; the run ends at the end of --fault-grace with status 1, naming the
    supervisor."""
    run = killed_run(tmp_path, 'supervisor', 0.3, params={'plant': {'lockstep_timeout': 1.5}},
                     args=('--fault-grace', '8'))
    assert 'supervisor stopped during the run (status 137 (killed by SIGKILL))' in run.stderr
    assert 'no verdict within 8 s of supervisor stopping: stopping the graph' in run.stderr
    summary = run.plant_summary()
    print(f'supervisor killed: {summary}')
    assert summary['supervisor_missing'] >= 3, summary
    assert summary['command_timeouts'] == 0  # the position controller commanded every step
    assert re.search(r'no /supervisor/state for t = [\d.]+ s within 1.5 s: proceeding without it',
                     run.log('plant'))
    assert_recorded_every_step(run)


def test_recorder_killed_its_complete_chunks_are_recovered(tmp_path, baseline):
    """The recorder (16 KiB chunks) is SIGKILLed at t = 1 s; with --fault-grace 0 the run ends at
    once, failed, naming the recorder (without it, the graph would run on: the recorder is not in
    the control loop). The bag -- no summary, no metadata.yaml -- gives back every complete chunk:
    an unbroken prefix of each topic, /odom equal to the unloaded run's, readable by rosbags."""
    from rosbags.highlevel import AnyReader

    from wmr_bag import reader as bag_reader
    from wmr_bag import recovery
    run = killed_run(tmp_path, 'recorder', 1.0, params={'recorder': {'chunk_size': 16384}},
                     args=('--fault-grace', '0'))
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
