"""The graph's speed, measured in one run (``scripts/benchmark.sh``): dense, Scheme 1, 1 kHz.

Prints, side by side:

- the graph's step time and real-time factor (simulated seconds per wall second), multi-process
  (``scripts/run_scenario.sh``: every node its own process, recorder and monitor included) and
  single-process (every node in one process, one executor; no recorder), and the control loop
  and monitor in one process with the recorder in a process of its own (``one_process``), with
  whether the bag holds every message the plant published;
- the ping-pong floor (``bench_pingpong``): one round trip between two processes, the least a
  lockstep step of a multi-process loop can cost; measured before and after the graph runs;
- the same-topology floor (``bench_floor``): bare publish/subscribe with the graph's processes,
  topics, hops and executor, no computation;
- the ratios of the graph to both floors;
- the middleware deliveries per step (one subscription callback each): for every topic published
  once per step, the number of subscriptions on it while the multi-process graph runs;
- real time (``--realtime-factor`` 1 and 0.5, multi-process, recorded), each factor with the
  default scheduling and, where SCHED_FIFO is permitted, with ``--realtime-priority`` 50: steps,
  deadline misses and command timeouts from the plant's summary, and the differences of the bag's
  figures from the lockstep bag's; and the same factors with the control loop in one process and
  the recorder its own (default scheduling).

``--live-view N`` measures instead the cost of the live view alone: N pairs of lockstep runs, each
pair one without and one with ``run_scenario.sh --live-view`` and a Foxglove client subscribed to
every channel (``bench_live_client``), Scheme 1 on a short polyline with one corner, and prints
both step times, their ratio and the CPU time of the live view.

Step times come from the plant's own wall clock between its first and last advance (its
``stepping wall``), so start-up and discovery do not count.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time

from .bench_floor import ROLES

PLANT_SUMMARY = re.compile(r'summary: (\d+) steps, sim time ([\d.]+) s;.*command timeouts (\d+);.*'
                           r'deadline misses (\d+);.*stepping wall ([\d.]+) s')
PER_STEP_TOPICS = ('clock', 'odom', 'wheel_states', 'reference', 'wheel_torque_cmd',
                   'supervisor/state')
FIGURES = ('completion_time_s', 'max_corner_overshoot_m', 'rms_path_error_m', 'max_speed_mps',
           'max_lateral_accel_mps2', 'max_angular_accel_radps2')


def _python(*args):
    return [sys.executable, '-m', *args]


def pingpong(steps: int) -> float:
    """Mean round trip [ms] between two processes (bench_pingpong)."""
    pong = subprocess.Popen(_python('wmr_analysis.bench_pingpong', '--role', 'pong'),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        out = subprocess.run(_python('wmr_analysis.bench_pingpong', '--role', 'ping', '--steps',
                                     str(steps)), capture_output=True, text=True, timeout=600,
                             check=True).stdout
    finally:
        pong.terminate()
        pong.wait(timeout=10)
    return json.loads(out.strip().splitlines()[-1])['round_trip_ms']


def floor_multi(steps: int) -> float:
    """ms per step of the same-topology floor with one process per role."""
    others = [subprocess.Popen(_python('wmr_analysis.bench_floor', '--roles', role),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
              for role in ROLES if role != 'plant']
    try:
        out = subprocess.run(_python('wmr_analysis.bench_floor', '--roles', 'plant', '--steps',
                                     str(steps), '--settle', '4'),
                             capture_output=True, text=True, timeout=600, check=True).stdout
    finally:
        for proc in others:
            proc.terminate()
        for proc in others:
            proc.wait(timeout=10)
    return json.loads(out.strip().splitlines()[-1])['step_ms']


def floor_single(steps: int) -> float:
    """ms per step of the same-topology floor with every role in one process; no recorder, like
    the graph's single-process run."""
    roles = [role for role in ROLES if role != 'sink_recorder']
    out = subprocess.run(_python('wmr_analysis.bench_floor', '--roles', ','.join(roles), '--steps',
                                 str(steps), '--settle', '0.5'),
                         capture_output=True, text=True, timeout=600, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])['step_ms']


COUNT_DELIVERIES = '''
import json, sys, time
import rclpy
from rclpy.node import Node
topics = sys.argv[1:]
rclpy.init(args=['--ros-args', '--disable-rosout-logs'])
node = Node('benchmark_graph_count', enable_rosout=False, start_parameter_services=False)
counts = dict.fromkeys(topics, 0)
deadline = time.monotonic() + 120
started = None
while time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.2)
    now = {t: node.count_subscribers('/' + t) for t in topics}
    counts = {t: max(counts[t], now[t]) for t in topics}
    if started is None and node.count_publishers('/supervisor/state'):
        started = time.monotonic()  # the graph steps; the recorder subscribes as it discovers
    if started is not None and time.monotonic() - started > 8.0:
        break
print(json.dumps(counts))
node.destroy_node()
rclpy.try_shutdown()
'''


def _live_view_client(out: str, run: subprocess.Popen):
    """The benchmark's Foxglove client of the run's live view (its address from the log)."""
    log = os.path.join(out, 'logs', 'live_view.log')
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and run.poll() is None:
        try:
            with open(log, encoding='utf-8') as f:
                match = re.search(r'on (ws://\S+) ', f.read())
        except OSError:
            match = None
        if match:
            return subprocess.Popen(_python('wmr_analysis.bench_live_client', '--url',
                                            match.group(1)), stdout=subprocess.PIPE, text=True)
        time.sleep(0.2)
    raise RuntimeError(f'the live view did not start (logs in {out}/logs)')


class NodeCpu:
    """The CPU time (user + system, every thread) of each node process of a run_scenario.sh, read
    from /proc every half second while it runs: the last reading before each node exits."""

    def __init__(self, script_pid: int):
        import threading
        self._pid, self.seconds, self._done = script_pid, {}, threading.Event()
        self._tick = os.sysconf('SC_CLK_TCK')
        self._thread = threading.Thread(target=self._poll, daemon=True)
        self._thread.start()

    def _children(self):
        for entry in os.listdir('/proc'):
            if not entry.isdigit():
                continue
            try:
                with open(f'/proc/{entry}/stat', encoding='utf-8') as f:
                    fields = f.read().rsplit(')', 1)[1].split()
                with open(f'/proc/{entry}/cmdline', 'rb') as f:
                    argv = f.read().decode(errors='replace').split('\0')
            except OSError:
                continue
            if int(fields[1]) == self._pid and '/lib/' in ' '.join(argv[:2]):
                names = [a.split(':=', 1)[1] for a in argv if a.startswith('__node:=')]
                name = names[-1] if names else argv[1].rsplit('/', 1)[-1]
                yield name, (int(fields[11]) + int(fields[12])) / self._tick

    def _poll(self):
        while not self._done.wait(0.5):
            for name, seconds in self._children():
                self.seconds[name] = seconds

    def stop(self) -> dict[str, float]:
        self._done.set()
        self._thread.join()
        return self.seconds


def graph_run(root: str, out: str, realtime_factor: float = 0.0, count: bool = False,
              live_view: bool = False, trajectory: str = 'dense', params: tuple = (),
              priority: int = 0):
    """One recorded multi-process run; (plant summary figures, deliveries per topic or None).
    With ``live_view``, also the live view (on any free port) and a client reading everything."""
    command = ['bash', os.path.join(root, 'scripts', 'run_scenario.sh'), '--trajectory', trajectory,
               '--scheme', '1', '--out', out]
    for file in params:
        command += ['--params-file', file]
    if realtime_factor:
        command += ['--realtime-factor', f'{realtime_factor:g}']
    if priority:
        command += ['--realtime-priority', str(priority)]
    if live_view:
        params = out.rstrip('/') + '.live_view.yaml'
        with open(params, 'w', encoding='utf-8') as f:
            f.write('/**/live_view:\n  ros__parameters:\n    port: 0\n')
        command += ['--live-view', '--params-file', params]
    run = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    cpu = NodeCpu(run.pid)
    deliveries = client = None
    if live_view:
        client = _live_view_client(out, run)
    if count:
        deliveries = json.loads(subprocess.run(
            [sys.executable, '-c', COUNT_DELIVERIES, *PER_STEP_TOPICS], capture_output=True,
            text=True, timeout=300, check=True).stdout.strip().splitlines()[-1])
    status = run.wait(timeout=3600)
    cpu_s = cpu.stop()
    received = None
    viewer_cpu = _cpu_seconds(os.path.join(out, 'logs', 'live_view.log')) if live_view else None
    if client is not None:
        try:
            received = json.loads(client.communicate(timeout=30)[0].strip().splitlines()[-1])
        except (subprocess.TimeoutExpired, IndexError, ValueError):
            client.kill()
            client.wait()
    if status != 0 and not realtime_factor:
        raise RuntimeError(f'run_scenario.sh exited {status} (logs in {out}/logs)')
    with open(os.path.join(out, 'logs', 'plant.log'), encoding='utf-8') as f:
        match = PLANT_SUMMARY.search(f.read())
    steps, timeouts, misses, wall = (int(match.group(1)), int(match.group(3)),
                                     int(match.group(4)), float(match.group(5)))
    with open(os.path.join(out, 'logs', 'scenario_monitor.log'), encoding='utf-8') as f:
        verdicts = [line.strip() for line in f if line.startswith('[monitor]')]
    return {'steps': steps, 'step_ms': 1e3 * wall / (steps - 1),
            'cpu_us_per_step': {name: round(1e6 * t / steps) for name, t in sorted(cpu_s.items())},
            'command_timeouts': timeouts,
            'deadline_misses': misses, 'exit_status': status,
            'verdict': verdicts[-1] if verdicts else '', 'live_view_client': received,
            'live_view_cpu_s': viewer_cpu}, deliveries


def fifo_permitted(priority: int) -> bool:
    """Whether this process may run a program under SCHED_FIFO ``priority`` (chrt)."""
    try:
        return subprocess.run(['chrt', '-f', str(priority), 'true'],
                              capture_output=True).returncode == 0
    except OSError:
        return False


def _cpu_seconds(log: str):
    """The CPU time [s] the live view reported for itself on exit (its last log line): in all,
    and while it served the run's simulated time, with that time [s]; or None."""
    try:
        with open(log, encoding='utf-8') as f:
            found = re.findall(r'CPU time ([\d.]+) s(?: \(([\d.]+) s while ([\d.]+) s)?', f.read())
    except OSError:
        return None
    if not found:
        return None
    total, running, sim = found[-1]
    return {'total': float(total), 'running': float(running) if running else None,
            'sim_s': float(sim) if sim else None}


LIVE_VIEW_PATH = '/**/trajectory_generator:\n  ros__parameters:\n    polyline:\n' \
    '      waypoints: [0.0, 0.0, 2.0, 0.0, 2.0, 2.0]\n'  # 4 m, one corner: about 6 s simulated


def live_view_overhead(root: str, work: str, pairs: int) -> dict:
    """Step time [ms] without and with the live view and a client, over ``pairs`` pairs of
    lockstep Scheme 1 runs on a short polyline (one corner), in the order A B B A A B ... so that
    a drift of the machine's load weighs on both alike."""
    path = os.path.join(work, 'short_path.yaml')
    with open(path, 'w', encoding='utf-8') as f:
        f.write(LIVE_VIEW_PATH)
    without, with_view, clients, cpu, steps = [], [], [], [], []
    for i in range(pairs):
        for live in ((False, True) if i % 2 == 0 else (True, False)):
            run, _ = graph_run(root, os.path.join(work, f'live{int(live)}-{i}'), live_view=live,
                               trajectory='polyline', params=(path,))
            (with_view if live else without).append(run['step_ms'])
            steps.append(run['steps'])
            if live:
                clients.append(run['live_view_client'])
                cpu.append(run['live_view_cpu_s'])
            print(f"[benchmark] pair {i + 1}/{pairs}, {'with' if live else 'without'} the live "
                  f"view: {run['step_ms']:.3f} ms/step over {run['steps']} steps"
                  + (f", live view CPU {run['live_view_cpu_s']} s, client received "
                     f"{run['live_view_client']}" if live else ''), flush=True)
    mean_without, mean_with = sum(without) / pairs, sum(with_view) / pairs
    return {'without_ms': without, 'with_ms': with_view, 'mean_without_ms': mean_without,
            'mean_with_ms': mean_with, 'ratio': mean_with / mean_without, 'clients': clients,
            'live_view_cpu_s': cpu, 'steps': steps}


def bag_figures(bag: str, config_dir: str) -> dict:
    from .analyze import analyze_bag
    _, metrics = analyze_bag(bag, config_dir)
    return metrics


ONE_PROCESS = '''
import json, sys
from pathlib import Path
from wmr_common.graph import Graph
from wmr_analysis.monitor_node import ScenarioMonitorNode
from wmr_controllers.controller_node import ControllerNode
from wmr_dynamics_sim.plant_node import ACK_TIMEOUT, PlantNode
from wmr_supervisor.supervisor_node import SupervisorNode
from wmr_trajectory.generator_node import TrajectoryGeneratorNode
work, factor, trajectory, record = Path(sys.argv[1]), float(sys.argv[2]), sys.argv[3], sys.argv[4]
def clock_recorded(plant):  # the recorder takes the other topics once the clock passes 0
    clock = next(t for t in plant.publish_counts if t.endswith('/clock'))
    return 'recorder' in {i.node_name for i in plant.get_subscriptions_info_by_topic(clock)}
with Graph(work, overrides={'trajectory_generator': {'trajectory': trajectory},
                            'plant': {'realtime_factor': factor}}) as g:
    monitor = g.add(ScenarioMonitorNode, exit_on_verdict=False)
    plant = g.add(PlantNode)
    g.add(TrajectoryGeneratorNode); g.add(ControllerNode, kind='position')
    g.add(ControllerNode, kind='heading')
    if record == 'record':  # no step without the supervisor: it joins once the clock is recorded
        g.spin_until(lambda: clock_recorded(plant), 60.0, what="the recorder's clock subscription")
    g.add(SupervisorNode)
    g.spin_until(lambda: monitor.verdict is not None, 3600.0)
    plant.wait_for_readers(ACK_TIMEOUT)
    print(json.dumps({'steps': plant.step, 'wall': plant.stepping_wall(),
                      'deadline_misses': plant.deadline_misses,
                      'command_timeouts': plant.command_timeouts, 'verdict': monitor.verdict,
                      'published': plant.publish_counts}))
'''


def _wait_for_recorder(path: str, process: subprocess.Popen, timeout: float) -> None:
    """Wait until the recorder ``process`` says in its log ``path`` that it records (as
    ``run_scenario.sh`` does); RuntimeError if it ends first or ``timeout`` s pass."""
    deadline = time.monotonic() + timeout
    while True:
        with open(path, encoding='utf-8') as f:
            if 'recording ' in f.read():
                return
        if process.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f'the recorder did not start (log: {path})')
        time.sleep(0.1)


def _warnings(*paths: str) -> list[str]:
    """The first 20 warning and error lines of the logs ``paths``."""
    lines = []
    for path in paths:
        with open(path, encoding='utf-8') as f:
            lines += [line.strip() for line in f if 'WARN' in line or 'ERROR' in line]
    return lines[:20]


def _loop(command: list, work: str) -> str:
    """Run the one-process loop; its standard output. Its output and log go to work/loop.log."""
    done = subprocess.run(command, capture_output=True, text=True, timeout=3600)
    log = os.path.join(work, 'loop.log')
    with open(log, 'w', encoding='utf-8') as f:
        f.write(done.stdout + done.stderr)
    if done.returncode != 0:
        raise RuntimeError(f'the one-process loop exited {done.returncode} (log: {log})')
    return done.stdout


def one_process(root: str, work: str, realtime_factor: float = 0.0, record: bool = False,
                trajectory: str = 'dense') -> dict:
    """The control loop and the monitor in one process, one executor (the harness the
    integration tests use); with ``record``, the recorder in a process of its own
    (``scripts/run_recorder.sh``, started first, stopped last; the supervisor, without which no
    step is taken, joins once the recorder has subscribed to the clock, as in ``run_scenario.sh``
    where it starts last), its bag in ``work/bag``. The plant's figures, and with ``record`` the
    bag's message counts."""
    os.makedirs(work, exist_ok=True)
    bag, log_path = os.path.join(work, 'bag'), os.path.join(work, 'recorder.log')
    command = [sys.executable, '-c', ONE_PROCESS, work, repr(realtime_factor), trajectory,
               'record' if record else 'alone']
    if not record:
        out = _loop(command, work)
    else:
        with open(log_path, 'w', encoding='utf-8') as log:
            recorder = subprocess.Popen(['bash', os.path.join(root, 'scripts', 'run_recorder.sh'),
                                         '--ros-args', '-p', f'recorder:output:={bag}'],
                                        stdout=log, stderr=subprocess.STDOUT)
            try:
                _wait_for_recorder(log_path, recorder, 30.0)
                out = _loop(command, work)
            finally:
                recorder.terminate()
                recorder.wait(timeout=60)
    run = json.loads(out.strip().splitlines()[-1])
    run['step_ms'] = 1e3 * run['wall'] / (run['steps'] - 1)
    run['verdict'] = f"monitor status {run['verdict']}"
    if record:
        from wmr_bag.reader import message_counts
        counts = message_counts(bag)
        run['recorded'] = {t: counts.get(t, 0) for t in run['published']}
        run['recorded_all'] = run['recorded'] == run['published']
        if not run['recorded_all']:  # what the loop and the recorder said of it
            run['warnings'] = _warnings(os.path.join(work, 'loop.log'), log_path)
    return run


def graph_single(root: str, work: str) -> tuple[float, int]:
    """Every node in one process, no recorder: (ms per lockstep step, steps)."""
    run = one_process(root, os.path.join(work, 'single'))
    return run['step_ms'], run['steps']


def _against_lockstep(base: dict, bag: str, config_dir: str, factor: float) -> dict:
    """Whether the run in ``bag`` completed, and its figures' differences from the lockstep
    bag's figures ``base``."""
    try:
        figures = bag_figures(bag, config_dir)
    except Exception as exc:  # noqa: BLE001 - a run that failed may leave no usable bag
        figures = None
        print(f'[benchmark] real time x{factor:g}: no figures ({exc})', flush=True)
    return {'completed': bool(figures and figures['completed']),
            'figure_differences': {} if figures is None else {
                k: (None if base[k] is None or figures[k] is None else abs(figures[k] - base[k]))
                for k in FIGURES}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='benchmark', description=__doc__.split('\n\n')[0])
    parser.add_argument('--floor-steps', type=int, default=5000)
    parser.add_argument('--realtime-factors', default='1,0.5', metavar='F,F',
                        help='the real-time runs, as realtime_factor values (empty: none)')
    parser.add_argument('--realtime-priority', type=int, default=50, metavar='P',
                        help='also run each real-time factor with run_scenario.sh '
                        '--realtime-priority P, where SCHED_FIFO is permitted (0: not)')
    parser.add_argument('--json', metavar='FILE', help='also write the figures as JSON')
    parser.add_argument('--live-view', type=int, default=0, metavar='PAIRS',
                        help='instead: the live view\'s cost, over PAIRS pairs of runs without and '
                        'with it (run_scenario.sh --live-view and a client reading every channel)')
    args = parser.parse_args(argv)
    root = os.environ.get('WMR_ROOT') or os.getcwd()
    if args.live_view > 0:
        with tempfile.TemporaryDirectory() as work:
            f = live_view_overhead(root, work, args.live_view)
        print(f"lockstep step time, Scheme 1 on a one-corner polyline, {args.live_view} pairs: without the live view "
              f"{f['mean_without_ms']:.3f} ms ({', '.join(f'{x:.3f}' for x in f['without_ms'])}), "
              f"with it and a client {f['mean_with_ms']:.3f} ms "
              f"({', '.join(f'{x:.3f}' for x in f['with_ms'])}): ratio {f['ratio']:.3f}")
        if args.json:
            with open(args.json, 'w', encoding='utf-8') as out:
                json.dump(f, out, indent=2)
        return 0
    config_dir = os.path.join(root, 'config')
    period_ms = 1.0  # config/robot.yaml control_period
    f = {'machine': f'{platform.node()} {platform.machine()} {os.cpu_count()} cores, '
                    f'Python {platform.python_version()}',
         'date': time.strftime('%Y-%m-%d %H:%M')}
    with tempfile.TemporaryDirectory() as work:
        def measured(key, value):
            f[key] = value
            print(f'[benchmark] {key}: {value}', flush=True)
            return value

        measured('pingpong_before_ms', pingpong(args.floor_steps))
        measured('floor_multi_ms', floor_multi(args.floor_steps))
        measured('floor_single_ms', floor_single(args.floor_steps))
        lockstep, deliveries = graph_run(root, os.path.join(work, 'multi'), count=True)
        measured('graph_multi_ms', lockstep['step_ms'])
        measured('cpu_us_per_step', lockstep['cpu_us_per_step'])
        f['graph_steps'] = lockstep['steps']
        f['deliveries_per_step'] = sum(deliveries.values())
        measured('deliveries_by_topic', deliveries)
        measured('graph_single_ms', graph_single(root, work)[0])
        recorded = one_process(root, os.path.join(work, 'one-process'), record=True)
        measured('graph_one_process_recorded_ms', recorded['step_ms'])
        f['one_process_recorded_all'] = recorded['recorded_all']
        measured('pingpong_after_ms', pingpong(args.floor_steps))
        factors = [float(x) for x in args.realtime_factors.split(',') if x.strip()]
        if factors:
            base = bag_figures(os.path.join(work, 'multi', 'bag'), config_dir)
        f['realtime'] = []
        priorities = [0]
        if args.realtime_priority and factors:
            if fifo_permitted(args.realtime_priority + 1):
                priorities.append(args.realtime_priority)
            else:
                print(f'[benchmark] SCHED_FIFO {args.realtime_priority + 1} is not permitted here: '
                      'real time with the default scheduling only', flush=True)
        for factor, priority in ((x, p) for x in factors for p in priorities):
            out = os.path.join(work, f'realtime-{factor:g}-{priority}')
            run, _ = graph_run(root, out, realtime_factor=factor, priority=priority)
            run['realtime_factor'] = factor
            run['realtime_priority'] = priority
            run['steps_per_wall_s'] = factor * 1e3 / period_ms
            run.update(_against_lockstep(base, os.path.join(out, 'bag'), config_dir, factor))
            print(f'[benchmark] real time x{factor:g}: {json.dumps(run)}', flush=True)
            f['realtime'].append(run)
        f['realtime_one_process'] = []
        for factor in factors:
            out = os.path.join(work, f'one-process-{factor:g}')
            run = one_process(root, out, factor, record=True)
            run['realtime_factor'] = factor
            run['steps_per_wall_s'] = factor * 1e3 / period_ms
            run.update(_against_lockstep(base, os.path.join(out, 'bag'), config_dir, factor))
            print(f'[benchmark] real time x{factor:g}, loop in one process: {json.dumps(run)}',
                  flush=True)
            f['realtime_one_process'].append(run)
    f['pingpong_ms'] = 0.5 * (f['pingpong_before_ms'] + f['pingpong_after_ms'])
    for kind in ('multi', 'single'):
        f[f'ratio_{kind}'] = f[f'graph_{kind}_ms'] / f[f'floor_{kind}_ms']
        f[f'rtf_graph_{kind}'] = period_ms / f[f'graph_{kind}_ms']
        f[f'rtf_floor_{kind}'] = period_ms / f[f'floor_{kind}_ms']
    f['ratio_multi_pingpong'] = f['graph_multi_ms'] / f['pingpong_ms']
    print(f"machine: {f['machine']}  ({f['date']})")
    print(f"control period {period_ms:g} ms; dense, Scheme 1: {f['graph_steps']} steps")
    print(f"ping-pong floor (two processes, one round trip): {f['pingpong_before_ms']:.3f} ms before, "
          f"{f['pingpong_after_ms']:.3f} ms after the graph runs")
    print(f"{'':16s}{'graph ms/step':>14s}{'floor ms/step':>14s}{'ratio':>8s}{'RTF graph':>11s}"
          f"{'RTF floor':>11s}")
    for kind in ('multi', 'single'):
        print(f"{kind + '-process':16s}{f[f'graph_{kind}_ms']:14.3f}{f[f'floor_{kind}_ms']:14.3f}"
              f"{f[f'ratio_{kind}']:8.2f}{f[f'rtf_graph_{kind}']:11.3f}{f[f'rtf_floor_{kind}']:11.3f}")
    print(f"multi-process graph / ping-pong round trip: {f['ratio_multi_pingpong']:.2f}")
    cpu = f['cpu_us_per_step']
    print(f"CPU per step (multi-process, every thread of each node): {sum(cpu.values())} us "
          f"({', '.join(f'{n} {us}' for n, us in cpu.items())})")
    print(f"deliveries per step (multi-process): {f['deliveries_per_step']} "
          f"({', '.join(f'{t} {n}' for t, n in deliveries.items())})")
    print(f"control loop and monitor in one process, recorder its own: "
          f"{f['graph_one_process_recorded_ms']:.3f} ms/step (RTF "
          f"{period_ms / f['graph_one_process_recorded_ms']:.3f}), every message recorded: "
          f"{'yes' if f['one_process_recorded_all'] else 'NO'}")
    for rt in f['realtime']:
        scheduling = (f"SCHED_FIFO {rt['realtime_priority']}" if rt['realtime_priority']
                      else 'default scheduling')
        print(_realtime_line(rt, f'every node its own process, {scheduling}'))
    for rt in f['realtime_one_process']:
        print(_realtime_line(rt, 'loop and monitor in one process, recorder its own') +
              f"; every message recorded: {'yes' if rt['recorded_all'] else 'NO'}")
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as out:
            json.dump(f, out, indent=2)
    return 0


def _realtime_line(rt: dict, how: str) -> str:
    diffs = rt['figure_differences']
    return (f"real time x{rt['realtime_factor']:g} ({rt['steps_per_wall_s']:.0f} steps per wall "
            f"second, {how}): {rt['steps']} steps, {rt['deadline_misses']} deadline misses "
            f"({100.0 * rt['deadline_misses'] / rt['steps']:.3f} %), {rt['command_timeouts']} "
            f"command timeouts, completed {rt['completed']} ({rt['verdict']}); differences from "
            "lockstep: " + (', '.join(f'{k} {v:.3g}' for k, v in diffs.items() if v is not None)
                           or 'n/a'))


def _main_interruptible(argv=None) -> int:
    try:
        return main(argv)
    except KeyboardInterrupt:
        print('[benchmark] interrupted: no figures written', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(_main_interruptible())
