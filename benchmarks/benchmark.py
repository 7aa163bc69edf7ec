"""The graph's speed, measured in one run (``scripts/benchmark.sh``): dense, Scheme 1, 1 kHz,
every run recorded, through the bring-up (``scripts/run_scenario.sh``) in both layouts.

Prints, side by side:

- the round trip between two processes (``bench_pingpong``), typed (rclpy's own nav_msgs/Odometry
  and sensor_msgs/JointState) and as the codec's bytes: the least a lockstep step of a
  multi-process loop can cost; measured before and after the graph runs;
- the same-topology floor (``bench_floor``): bare publish/subscribe with the graph's processes,
  topics, hops and executor, no computation, multi-process and in one process;
- the graph's lockstep step time and real-time factor in each layout -- ``composed`` (the control
  loop in one process, the recorder and the monitor in their own) and ``processes`` (every node
  its own process) -- with the CPU time of each process per step, whether the bag holds every
  message the plant published, and the ratios to the round trips;
- the middleware deliveries per step (one subscription callback each) of the processes layout;
- real time (``--realtime-factors``, default 1 and 0.5) in each layout, with the default
  scheduling and, where SCHED_FIFO is permitted, with ``--realtime-priority`` 50; and the
  processes layout at the control periods of ``--periods`` (default 2 ms: 500 Hz): steps,
  deadline misses, command timeouts, every message recorded or not, and the differences of the
  bag's figures from the lockstep bag's.

``--live-view N`` measures instead the cost of the live view alone: N pairs of lockstep runs, each
pair one without and one with ``run_scenario.sh --live-view`` and a Foxglove client subscribed to
every channel (``bench_live_client``), Scheme 1 on a short polyline with one corner, and prints
both step times, their ratio and the CPU time of the live view.

Step times come from the plant's own wall clock between its first and last advance (run.json's
``stepping_wall_s``), so start-up and discovery do not count.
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

from wmr_common.entry import child_environment
from wmr_common.node_support import fifo_permitted

from bench_floor import ROLES  # beside this file (run as a script: its folder is on sys.path)

LAYOUTS = ('composed', 'processes')
PLANT_TOPICS = ('clock', 'odom', 'wheel_states')
PER_STEP_TOPICS = ('clock', 'odom', 'wheel_states', 'reference', 'wheel_torque_cmd',
                   'supervisor/state')
FIGURES = ('completion_time_s', 'max_corner_overshoot_m', 'rms_path_error_m', 'max_speed_mps',
           'max_lateral_accel_mps2', 'max_angular_accel_radps2')


def _python(module: str, *args: str) -> list[str]:
    """The command that runs ``benchmarks/MODULE.py`` (a file of this folder, which is not
    installed) with ``args``."""
    return [sys.executable, os.path.join(os.path.dirname(os.path.abspath(__file__)), f'{module}.py'),
            *args]


def pingpong(steps: int, typed: bool = False) -> float:
    """Mean round trip [ms] between two processes (bench_pingpong), as bytes or ``typed``."""
    flags = ('--typed',) if typed else ()
    pong = subprocess.Popen(_python('bench_pingpong', '--role', 'pong', *flags),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        out = subprocess.run(_python('bench_pingpong', '--role', 'ping', '--steps',
                                     str(steps), *flags), capture_output=True, text=True,
                             timeout=600, check=True).stdout
    finally:
        pong.terminate()
        pong.wait(timeout=10)
    return json.loads(out.strip().splitlines()[-1])['round_trip_ms']


def floor_multi(steps: int) -> float:
    """ms per step of the same-topology floor with one process per role."""
    others = [subprocess.Popen(_python('bench_floor', '--roles', role),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
              for role in ROLES if role != 'plant']
    try:
        out = subprocess.run(_python('bench_floor', '--roles', 'plant', '--steps',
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
    out = subprocess.run(_python('bench_floor', '--roles', ','.join(roles), '--steps',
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
            return subprocess.Popen(_python('bench_live_client', '--url',
                                            match.group(1)), stdout=subprocess.PIPE, text=True)
        time.sleep(0.2)
    raise RuntimeError(f'the live view did not start (logs in {out}/logs)')


class NodeCpu:
    """The CPU time (user + system, every thread) of each process a run started (the bring-up's
    children: ``loop``, ``recorder``, ``plant``...), read from /proc every half second while it
    runs: the last reading before each exits."""

    def __init__(self, script_pid: int):
        import threading
        self.seconds: dict[str, float] = {}
        self._pid, self._done = script_pid, threading.Event()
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
              priority: int = 0, layout: str = 'composed'):
    """One recorded run through the bring-up; (its figures, deliveries per topic or None).
    With ``live_view``, also the live view (on any free port) and a client reading everything."""
    command = ['bash', os.path.join(root, 'scripts', 'run_scenario.sh'), '--trajectory', trajectory,
               '--scheme', '1', '--out', out, '--layout', layout]
    for file in params:
        command += ['--params-file', file]
    if realtime_factor:
        command += ['--realtime-factor', f'{realtime_factor:g}']
    if priority:
        command += ['--realtime-priority', str(priority)]
    if live_view:
        live_params = out.rstrip('/') + '.live_view.yaml'
        with open(live_params, 'w', encoding='utf-8') as f:
            f.write('/**/live_view:\n  ros__parameters:\n    port: 0\n')
        command += ['--live-view', '--params-file', live_params]
    run = subprocess.Popen(command, stdout=subprocess.DEVNULL, env=child_environment())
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
    with open(os.path.join(out, 'run.json'), encoding='utf-8') as f:
        record = json.load(f)
    steps = record['steps']
    plant = {t: v for t, v in record['topics'].items() if t.rsplit('/', 1)[-1] in PLANT_TOPICS}
    return {'layout': layout, 'steps': steps,
            'step_ms': 1e3 * record['stepping_wall_s'] / (steps - 1),
            'cpu_us_per_step': {name: round(1e6 * t / steps) for name, t in sorted(cpu_s.items())},
            'command_timeouts': record['command_timeouts'],
            'deadline_misses': record['deadline_misses'], 'exit_status': status,
            'verdict': record['verdict']['reason'] or '',
            'recorded_all': all(v['published'] == v['recorded'] for v in plant.values()),
            'topics': plant, 'live_view_client': received,
            'live_view_cpu_s': viewer_cpu}, deliveries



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
    without: list[float] = []
    with_view: list[float] = []
    clients, cpu, steps = [], [], []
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
    from wmr_analysis.analyze import analyze_bag
    _, metrics = analyze_bag(bag, config_dir)
    return metrics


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


PERIOD_VARIANT = '/**:\n  ros__parameters:\n    control_period: {period!r}\n'


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='benchmark', description=__doc__.split('\n\n')[0],
                                     allow_abbrev=False)
    parser.add_argument('--floor-steps', type=int, default=5000)
    parser.add_argument('--realtime-factors', default='1,0.5', metavar='F,F',
                        help='the real-time runs, as realtime_factor values (empty: none)')
    parser.add_argument('--realtime-priority', type=int, default=50, metavar='P',
                        help='also run each real-time factor with run_scenario.sh '
                        '--realtime-priority P, where SCHED_FIFO is permitted (0: not)')
    parser.add_argument('--periods', default='0.002', metavar='T,T',
                        help='control periods [s] of further real-time runs (factor 1) of the '
                        'processes layout (empty: none)')
    parser.add_argument('--json', metavar='FILE', help='also write the figures as JSON')
    parser.add_argument('--live-view', type=int, default=0, metavar='PAIRS',
                        help='instead: the live view\'s cost, over PAIRS pairs of runs without and '
                        'with it (run_scenario.sh --live-view and a client reading every channel)')
    args = parser.parse_args(argv)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the repository's
    if args.live_view > 0:
        with tempfile.TemporaryDirectory() as work:
            f = live_view_overhead(root, work, args.live_view)
        print(f"lockstep step time, Scheme 1 on a one-corner polyline, {args.live_view} pairs: without the live view "
              f"{f['mean_without_ms']:.3f} ms ({', '.join(f'{x:.3f}' for x in f['without_ms'])}), "
              f"with it and a client {f['mean_with_ms']:.3f} ms "
              f"({', '.join(f'{x:.3f}' for x in f['with_ms'])}): ratio {f['ratio']:.3f}")
        if args.json:
            with open(args.json, 'w', encoding='utf-8') as stream:
                json.dump(f, stream, indent=2)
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

        measured('pingpong_typed_before_ms', pingpong(args.floor_steps, typed=True))
        measured('pingpong_bytes_before_ms', pingpong(args.floor_steps))
        measured('floor_multi_ms', floor_multi(args.floor_steps))
        measured('floor_single_ms', floor_single(args.floor_steps))
        f['lockstep'] = {}
        for layout in LAYOUTS:
            run, deliveries = graph_run(root, os.path.join(work, f'lockstep-{layout}'),
                                        count=layout == 'processes', layout=layout)
            measured(f'lockstep_{layout}', run)
            f['lockstep'][layout] = run
            if deliveries is not None:
                f['deliveries_per_step'] = sum(deliveries.values())
                measured('deliveries_by_topic', deliveries)
        measured('pingpong_typed_after_ms', pingpong(args.floor_steps, typed=True))
        measured('pingpong_bytes_after_ms', pingpong(args.floor_steps))
        factors = [float(x) for x in args.realtime_factors.split(',') if x.strip()]
        periods = [float(x) for x in args.periods.split(',') if x.strip()]
        base = bag_figures(os.path.join(work, 'lockstep-composed', 'bag'), config_dir)
        priorities = [0]
        if args.realtime_priority and (factors or periods):
            if fifo_permitted(args.realtime_priority + 1):
                priorities.append(args.realtime_priority)
            else:
                print(f'[benchmark] SCHED_FIFO {args.realtime_priority + 1} is not permitted here: '
                      'real time with the default scheduling only', flush=True)
        f['realtime'] = []
        plan = [(layout, factor, priority, period_ms * 1e-3) for layout in LAYOUTS
                for factor in factors for priority in priorities]
        plan += [('processes', 1.0, priority, period) for period in periods
                 for priority in priorities]
        for layout, factor, priority, period in plan:
            out = os.path.join(work, f'realtime-{layout}-{factor:g}-{priority}-{period:g}')
            params: tuple = ()
            if abs(period - period_ms * 1e-3) > 1e-12:
                variant = out + '.period.yaml'
                with open(variant, 'w', encoding='utf-8') as file:
                    file.write(PERIOD_VARIANT.format(period=period))
                params = (variant,)
            run, _ = graph_run(root, out, realtime_factor=factor, priority=priority,
                               layout=layout, params=params)
            run.update(realtime_factor=factor, realtime_priority=priority, control_period=period,
                       steps_per_wall_s=factor / period)
            same_period = not params
            run.update(_against_lockstep(base, os.path.join(out, 'bag'), config_dir, factor)
                       if same_period else {'completed': run['exit_status'] == 0,
                                            'figure_differences': {}})
            print(f'[benchmark] real time: {json.dumps(run)}', flush=True)
            f['realtime'].append(run)
    for kind in ('typed', 'bytes'):
        f[f'pingpong_{kind}_ms'] = 0.5 * (f[f'pingpong_{kind}_before_ms'] +
                                          f[f'pingpong_{kind}_after_ms'])
    print(f"machine: {f['machine']}  ({f['date']})")
    print(f"control period {period_ms:g} ms; dense, Scheme 1, recorded: "
          f"{f['lockstep']['composed']['steps']} steps")
    print(f"round trip between two processes: typed {f['pingpong_typed_ms']:.3f} ms "
          f"({f['pingpong_typed_before_ms']:.3f} before, {f['pingpong_typed_after_ms']:.3f} after "
          f"the graph runs), as bytes {f['pingpong_bytes_ms']:.3f} ms "
          f"({f['pingpong_bytes_before_ms']:.3f}, {f['pingpong_bytes_after_ms']:.3f})")
    print(f"same-topology floor: multi-process {f['floor_multi_ms']:.3f} ms/step, one process "
          f"{f['floor_single_ms']:.3f} ms/step")
    print(f"{'lockstep':12s}{'ms/step':>9s}{'RTF':>8s}{'/typed RT':>11s}{'/bytes RT':>11s}"
          f"{'CPU us/step':>13s}  recorded all")
    for layout in LAYOUTS:
        run = f['lockstep'][layout]
        cpu = run['cpu_us_per_step']
        print(f"{layout:12s}{run['step_ms']:9.3f}{period_ms / run['step_ms']:8.2f}"
              f"{run['step_ms'] / f['pingpong_typed_ms']:11.2f}"
              f"{run['step_ms'] / f['pingpong_bytes_ms']:11.2f}{sum(cpu.values()):13d}  "
              f"{'yes' if run['recorded_all'] else 'NO'}  "
              f"({', '.join(f'{n} {us}' for n, us in cpu.items())})")
    if 'deliveries_per_step' in f:
        print(f"deliveries per step (processes): {f['deliveries_per_step']} "
              f"({', '.join(f'{t} {n}' for t, n in f['deliveries_by_topic'].items())})")
    for rt in f['realtime']:
        scheduling = (f"SCHED_FIFO {rt['realtime_priority']}" if rt['realtime_priority']
                      else 'default scheduling')
        print(_realtime_line(rt, f"{rt['layout']}, {scheduling}"))
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(f, stream, indent=2)
    return 0


def _realtime_line(rt: dict, how: str) -> str:
    diffs = rt['figure_differences']
    return (f"real time x{rt['realtime_factor']:g} at {1.0 / rt['control_period']:.0f} Hz "
            f"({rt['steps_per_wall_s']:.0f} steps per wall second, {how}): {rt['steps']} steps, "
            f"{rt['deadline_misses']} deadline misses "
            f"({100.0 * rt['deadline_misses'] / rt['steps']:.3f} %), {rt['command_timeouts']} "
            f"command timeouts, every message recorded: {'yes' if rt['recorded_all'] else 'NO'}, "
            f"completed {rt['completed']}; differences from lockstep: "
            + (', '.join(f'{k} {v:.3g}' for k, v in diffs.items() if v is not None) or 'n/a'))


def _main_interruptible(argv=None) -> int:
    try:
        return main(argv)
    except KeyboardInterrupt:
        print('[benchmark] interrupted: no figures written', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(_main_interruptible())
