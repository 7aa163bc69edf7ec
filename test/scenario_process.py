"""Multi-process helpers for the fault and bad-input tests: one ``scripts/run_scenario.sh`` run (the
bring-up, ``ros2 run wmr_bringup run``) as a process of its own on a DDS domain of its own, in
either layout, the processes it started, their logs and its ``run.json``.

    from scenario_process import ScenarioRun, domain_id
    with ScenarioRun(tmp_path / 'run', domain_id(), params={...}) as run:  # stop() on leaving
        run.wait_for_sim_time(0.3)        # the monitor's progress lines (progress_period 0.1 s)
        run.kill('position_controller')
        run.wait(timeout=120)
    run.returncode, run.statuses(), run.plant_summary()

To import it from a test in this folder (pytest runs with ``--import-mode=importlib``)::

    sys.path.insert(0, str(Path(__file__).resolve().parent))
"""
from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import time
from pathlib import Path
from typing import Any, Mapping

import yaml
from wmr_common.graph import Graph, write_parameter_file

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / 'scripts' / 'run_scenario.sh'
NS = 1_000_000_000

# The short trajectory of the fault tests: 1 m along +x, a corner, 1 m along +y (2 s at 1 m/s;
# about 4 s simulated with Scheme 1's turn on the spot, 30 s of wall time on the shared machine).
SHORT_PATH = [0.0, 0.0, 1.0, 0.0, 1.0, 1.0]
# Executable of each node, as the last two parts of the path `ros2 run` executes; the controllers
# are the generic executable, told apart by their `-r __node:=NAME`.
EXECUTABLES = {
    'plant': 'wmr_dynamics_sim/plant',
    'trajectory_generator': 'wmr_trajectory/trajectory_generator',
    'supervisor': 'wmr_supervisor/supervisor',
    'recorder': 'wmr_bag/recorder',
    'scenario_monitor': 'wmr_analysis/scenario_monitor',
    'live_view': 'wmr_analysis/live_view',
}
CONTROLLER_EXECUTABLE = 'wmr_controllers/controller'
SUMMARY = re.compile(
    r'\[plant\] summary: (?P<steps>\d+) steps, sim time (?P<sim>[\d.]+) s; published /clock '
    r'(?P<clock>\d+), /odom (?P<odom>\d+), /wheel_states (?P<wheels>\d+); command timeouts '
    r'(?P<command_timeouts>\d+); invalid commands (?P<invalid>\d+)(?: \((?P<reasons>[^)]*)\))?; '
    r'duplicates (?P<duplicates>\d+); deadline misses (?P<deadline_misses>\d+); '
    r'supervisor-missing steps (?P<supervisor_missing>\d+)')


def domain_id() -> int:
    """A DDS domain for one test's graph alone (101-232, or this worker's share of them:
    WMR_TEST_DOMAINS, set by conftest.py; test sessions draw 1-100)."""
    low, high = os.environ.get('WMR_TEST_DOMAINS', '101-232').split('-')
    return random.SystemRandom().randint(int(low), int(high))


def ros_env(domain: int) -> dict:
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                PYTHONUNBUFFERED='1')


def short_run_parameters(**sections: Mapping[str, Any]) -> dict:
    """The parameter sections of a short run: the short polyline, progress lines every 0.1 s
    (the tests watch the simulated time in them), plus ``sections`` (node -> {name: value})."""
    out: dict[str, dict] = {'trajectory_generator': {'polyline.waypoints': SHORT_PATH},
                              'scenario_monitor': {'progress_period': 0.1}}
    for node, values in sections.items():
        out.setdefault(node, {}).update(values)
    return out


def parse_summary(text: str) -> dict | None:
    """The plant's shutdown summary line as numbers (``reasons``: invalid commands by reason)."""
    m = SUMMARY.search(text)
    if m is None:
        return None
    out: dict[str, Any] = {k: (float(v) if k == 'sim' else int(v)) for k, v in m.groupdict().items()
                           if k != 'reasons'}
    out['reasons'] = {r: int(n) for r, n in
                      (item.rsplit(' ', 1) for item in (m.group('reasons') or '').split(', ') if item)}
    return out


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / 'stat').read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(entry.name))
    return out


def alive(pid: int) -> bool:
    """Whether the process exists and is not a zombie waiting to be reaped."""
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state != 'Z'


LOOP_NODES = ('plant', 'trajectory_generator', 'supervisor')  # and the controllers


class ScenarioRun:
    """``scripts/run_scenario.sh --trajectory polyline --scheme N --out DIR --layout L
    --params-file P`` in a new session on DDS domain ``domain``, P being the short-run parameters
    plus ``params`` (node -> {name: value}). stdout and stderr go to DIR.stdout / DIR.stderr beside
    DIR."""

    def __init__(self, out: Path, domain: int, params: Mapping[str, Mapping[str, Any]] | None = None,
                 scheme: str = '1', args: tuple = (), trajectory: str = 'polyline',
                 layout: str = 'processes'):
        self.out = Path(out)
        self.domain = domain
        self.layout = layout
        self.out.parent.mkdir(parents=True, exist_ok=True)
        self.params_file = write_parameter_file(self.out.parent / f'{self.out.name}.params.yaml',
                                                short_run_parameters(**(params or {})))
        self.stdout_path = self.out.parent / f'{self.out.name}.stdout'
        self.stderr_path = self.out.parent / f'{self.out.name}.stderr'
        command = ['bash', str(SCRIPT), '--trajectory', trajectory, '--scheme', str(scheme),
                   '--out', str(self.out), '--layout', layout, '--params-file',
                   str(self.params_file), *map(str, args)]
        with open(self.stdout_path, 'w') as stdout, open(self.stderr_path, 'w') as stderr:
            self.process = subprocess.Popen(command, stdout=stdout, stderr=stderr, cwd=ROOT,
                                            env=ros_env(domain), start_new_session=True)
        self.started = time.monotonic()

    # --- while it runs -------------------------------------------------------------------------
    @property
    def pid(self) -> int:
        return self.process.pid

    def log(self, node: str) -> str:
        """The log of ``node``'s process (the composed loop's for a loop node)."""
        try:
            return (self.out / 'logs' / f'{self.process_of(node)}.log').read_text(errors='replace')
        except OSError:
            return ''

    def process_of(self, node: str) -> str:
        listeners = ('recorder', 'scenario_monitor', 'live_view')
        return 'loop' if self.layout == 'composed' and node not in listeners else node

    def record(self) -> dict:
        """The run's run.json ({} before it exists)."""
        try:
            return json.loads((self.out / 'run.json').read_text())
        except (OSError, ValueError):
            return {}

    def progress(self) -> tuple[float, str]:
        """The newest simulated time and mode the monitor has printed ((-1, '?') before)."""
        lines = re.findall(r'^\[monitor\] t=([\d.]+) s / \S+ s, mode (\S+),',
                           self.log('scenario_monitor'), re.M)
        return (float(lines[-1][0]), lines[-1][1]) if lines else (-1.0, '?')

    def sim_time(self) -> float:
        return self.progress()[0]

    def wait_until(self, condition, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        while not condition():
            if self.process.poll() is not None:
                raise AssertionError(f'run_scenario.sh ended (status {self.process.returncode}) '
                                     f'before {what}:\n{self.report()}')
            if time.monotonic() > deadline:
                raise AssertionError(f'not within {timeout:g} s: {what}\n{self.report()}')
            time.sleep(0.05)

    def wait_for_sim_time(self, t: float, timeout: float = 240.0):
        self.wait_until(lambda: self.sim_time() >= t, timeout, f'simulated time {t:g} s')

    def node_pids(self) -> dict[str, int]:
        """Node name -> PID of the process each node runs in: from run.json once every process
        has started, else from the bring-up's child processes."""
        record = self.record()
        if record:
            return {node: record['processes'][info['process']]['pid']
                    for node, info in record['nodes'].items()}
        out = {}
        for child in _children(self.pid):
            try:
                argv = Path(f'/proc/{child}/cmdline').read_bytes().split(b'\0')
            except OSError:
                continue
            args = [a.decode(errors='replace') for a in argv]
            text = ' '.join(args[:2])
            for name, executable in EXECUTABLES.items():
                if f'/lib/{executable}' in text:
                    out[name] = child
            if f'/lib/{CONTROLLER_EXECUTABLE}' in text:
                names = [a.split(':=', 1)[1] for a in args if a.startswith('__node:=')]
                if names:
                    out[names[-1]] = child
        return out

    def pid_of(self, node: str) -> int:
        pids = self.node_pids()
        assert node in pids, f'no {node} process among {pids}'
        return pids[node]

    def kill(self, node: str, sig=signal.SIGKILL) -> int:
        pid = self.pid_of(node)
        os.kill(pid, sig)
        return pid

    # --- after it ended ------------------------------------------------------------------------
    def wait(self, timeout: float = 300.0) -> int:
        try:
            status = self.process.wait(timeout=timeout)
            self.wall = time.monotonic() - self.started
            return status
        except subprocess.TimeoutExpired:
            self.stop()
            raise AssertionError(f'run_scenario.sh still running after {timeout:g} s:\n{self.report()}')

    def stop(self):
        """Kill the script and every process of every group it started (a test that failed)."""
        if self.process.poll() is None:
            pids = list(self.node_pids().values())
            os.killpg(self.pid, signal.SIGKILL)
            for pid in pids:
                try:
                    os.killpg(pid, signal.SIGKILL)
                except OSError:
                    pass
            self.process.wait(timeout=30)

    def __enter__(self) -> 'ScenarioRun':
        return self

    def __exit__(self, *exc):
        self.stop()

    @property
    def returncode(self) -> int | None:
        return self.process.returncode

    @property
    def stdout(self) -> str:
        return self.stdout_path.read_text(errors='replace')

    @property
    def stderr(self) -> str:
        return self.stderr_path.read_text(errors='replace')

    def statuses(self) -> dict[str, str]:
        """Process name -> its exit status, from run.json (as strings, as a shell prints them)."""
        record = self.record()
        assert record.get('state') == 'ended', self.report()
        return {name: str(p['exit_status']) for name, p in record['processes'].items()}

    def plant_summary(self) -> dict:
        """The plant's figures, from run.json (the names of the plant's summary line)."""
        plant = self.record().get('plant')
        assert plant, f'no plant report in run.json:\n{self.report()}'
        published = plant['published']
        topic = lambda name: next(n for t, n in published.items() if t.endswith('/' + name))
        reasons = {r: n for r, n in plant['invalid_commands'].items() if n}
        return {'steps': plant['steps'], 'sim': plant['sim_time_s'], 'clock': topic('clock'),
                'odom': topic('odom'), 'wheels': topic('wheel_states'),
                'command_timeouts': plant['command_timeouts'], 'invalid': sum(reasons.values()),
                'reasons': reasons, 'duplicates': plant['duplicate_commands'],
                'deadline_misses': plant['deadline_misses'],
                'supervisor_missing': plant['supervisor_missing']}

    def report(self) -> str:
        return (f'--- stdout (tail)\n{self.stdout[-3000:]}\n--- stderr (tail)\n{self.stderr[-3000:]}')

    @property
    def bag(self) -> Path:
        return self.out / 'bag'


def odom_sequence(bag) -> list[tuple]:
    """(stamp ns, x, y, qz, qw, v, omega) of every /odom of a bag, in stamp order."""
    from wmr_bag import reader as bag_reader
    out = []
    for m in bag_reader.iter_messages(str(bag), ['/odom']):
        o = m.message
        p, q, tw = o.pose.pose.position, o.pose.pose.orientation, o.twist.twist
        out.append((o.header.stamp.sec * NS + o.header.stamp.nanosec, p.x, p.y, q.z, q.w,
                    tw.linear.x, tw.angular.z))
    return sorted(out)


def bag_counts(bag: Path) -> dict:
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return {t['topic_metadata']['name']: t['message_count'] for t in info['topics_with_message_count']}


def assert_recorded_every_step(run: ScenarioRun, but_last: int = 0):
    """The bag is finalized and holds every /odom the plant published, stamps 0, T, 2T, ...
    (``but_last``: up to that many of the last ones, published as the plant was stopped, may be
    missing: docs/faults.md, "Limitations")."""
    assert (run.bag / 'metadata.yaml').exists(), f'bag not finalized: {os.listdir(run.bag)}'
    published = run.plant_summary()['odom']
    recorded = bag_counts(run.bag)['/odom']
    assert published - but_last <= recorded <= published, (recorded, published)
    stamps = [row[0] for row in odom_sequence(run.bag)]
    assert stamps == [k * 1_000_000 for k in range(recorded)]


class Peer(Graph):
    """One node, ``peer.node``, in the test process on DDS domain ``domain`` (a private context and
    executor: test/graph.py), standing in for the rest of the graph beside node processes.

        with Peer(domain) as peer:
            pub = peer.node.create_publisher(...)
            peer.spin_until(lambda: ..., timeout=10.0, what='...')
    """

    def __init__(self, domain: int, name: str = 'test_peer'):
        from rclpy.node import Node
        super().__init__(files=[], domain_id=domain, ros_args=['--disable-rosout-logs'])
        self.node = self.add(Node, node_name=name, enable_rosout=False)


def start_node(script: str, *args, domain: int, log: Path) -> subprocess.Popen:
    """``scripts/<script> ARGS`` as its own process (and session) on ``domain``, output to ``log``."""
    with open(log, 'w') as out:
        return subprocess.Popen(['bash', str(ROOT / 'scripts' / script), *map(str, args)],
                                stdout=out, stderr=subprocess.STDOUT, cwd=ROOT,
                                env=ros_env(domain), start_new_session=True)


def stop_node(process: subprocess.Popen, sig=signal.SIGINT, timeout: float = 20.0) -> int:
    """Signal the node's process group and return its exit status (SIGKILL after ``timeout``)."""
    if process.poll() is None:
        os.killpg(process.pid, sig)
        try:
            process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=10)
    return process.returncode


# rclpy's Node.destroy_node -> the rcl node's destruction (destroy_when_not_in_use) now and then
# does not return on this machine's Fast DDS when several nodes stop at once (seen in about one
# suite run in three: one controller of seven nodes). run_node's teardown watch prints the stack.
RCLPY_DESTROY_HANG = re.compile(r'Timeout \(0:00:02\)!\nThread 0x[0-9a-f]+ \(most recent call '
                                r'first\):\n  File "[^"]*/rclpy/node\.py", line \d+ in destroy_node')


def hung_in_rclpy_teardown(logs: Path, statuses: dict[str, str]) -> set[str]:
    """The nodes killed at the stop (status 137) whose log shows them stuck in rclpy's node
    destruction: a known hang outside this workspace's code, after their own work was done."""
    out = set()
    for name, status in statuses.items():
        try:
            text = (Path(logs) / f'{name}.log').read_text(errors='replace')
        except OSError:
            continue
        if status == '137' and RCLPY_DESTROY_HANG.search(text):
            out.add(name)
    return out


def expected_statuses(logs: Path, statuses: dict[str, str],
                      clean: dict[str, str] | None = None) -> dict[str, str]:
    """The statuses a clean stop gives: 0 for every node (or its status in ``clean``, e.g. the
    monitor's 5 when stopped before a verdict), but 137 for one killed in rclpy's known teardown
    hang (:func:`hung_in_rclpy_teardown`, docs/faults.md)."""
    hung = hung_in_rclpy_teardown(logs, statuses)
    clean = clean or {}
    return {name: ('137' if name in hung else clean.get(name, '0')) for name in statuses}
