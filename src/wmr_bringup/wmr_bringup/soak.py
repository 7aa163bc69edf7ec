"""The soak of the bring-up's stop (``scripts/soak.sh N``): N consecutive short runs in each layout,
every second one stopped by SIGINT at a random moment, and how many processes had to be killed
at their stop (a node that does not exit within the bring-up's stop timeout is SIGKILLed and
``run.json`` says so).

    python -m wmr_bringup.soak N [--layout composed|processes] [--out DIR] [--seed S]

Each run is ``ros2 run wmr_bringup run`` on Scheme 1's short polyline (1 m, a corner, 1 m), in a
session of its own on this process's ROS domain; SIGINT goes to the bring-up alone, as a
terminal's Ctrl-C reaches a command whose children run in process groups of their own. One line a
run, then per layout the runs, the statuses and the processes killed at their stop. Exit status 0
when no process was killed and every run ended as it should (0 complete, 130 interrupted), else 1;
2 bad arguments.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from typing import Sequence

from .spec import LAYOUTS

SHORT_PATH = ('/**/trajectory_generator:\n  ros__parameters:\n    polyline:\n'
              '      waypoints: [0.0, 0.0, 1.0, 0.0, 1.0, 1.0]\n')
RUN_TIMEOUT = 600.0  # s of wall time for one run, then it is killed and counted as hung


def one_run(out: str, layout: str, params: str, interrupt_after: float | None) -> dict:
    """One run; what it ended with: exit status, the processes killed at their stop, wall time."""
    command = [sys.executable, '-m', 'wmr_bringup.run', '--trajectory', 'polyline', '--scheme',
               '1', '--out', out, '--layout', layout, '--params-file', params]
    started = time.monotonic()
    with open(out + '.log', 'w', encoding='utf-8') as log:
        process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL, start_new_session=True)
        try:
            if interrupt_after is not None:
                try:
                    process.wait(timeout=interrupt_after)
                except subprocess.TimeoutExpired:
                    process.send_signal(signal.SIGINT)
            status = process.wait(timeout=RUN_TIMEOUT)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            status = process.wait()
            return {'status': 'hung', 'killed': ['run'], 'wall_s': time.monotonic() - started}
    killed = []
    try:
        with open(os.path.join(out, 'run.json'), encoding='utf-8') as f:
            record = json.load(f)
        killed = [name for name, p in record['processes'].items() if p['killed']]
    except (OSError, ValueError, KeyError):
        pass  # stopped before the run started: nothing was started, nothing to kill
    return {'status': status, 'killed': killed, 'wall_s': time.monotonic() - started}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='scripts/soak.sh', allow_abbrev=False,
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('runs', type=int, metavar='N', help='runs per layout (>= 1)')
    parser.add_argument('--layout', choices=LAYOUTS, action='append',
                        help='only this layout (repeatable; default: both)')
    parser.add_argument('--out', default=None, metavar='DIR',
                        help='keep the runs in DIR (a new or empty directory; default: a '
                        'temporary one, removed at the end)')
    parser.add_argument('--seed', type=int, default=None, help='of the random SIGINT moments')
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error('N must be at least 1')
    if args.out and os.path.exists(args.out) and (not os.path.isdir(args.out)
                                                  or os.listdir(args.out)):
        parser.error(f'--out {args.out!r} exists and is not an empty directory')
    layouts = args.layout or list(LAYOUTS)
    rng = random.Random(args.seed)
    keep = args.out is not None
    work = os.path.abspath(args.out) if keep else tempfile.mkdtemp(prefix='wmr-soak-')
    os.makedirs(work, exist_ok=True)
    params = os.path.join(work, 'short.yaml')
    with open(params, 'w', encoding='utf-8') as f:
        f.write(SHORT_PATH)
    totals = {}
    try:
        for layout in layouts:
            results = []
            for i in range(args.runs):
                interrupt = rng.uniform(0.5, 20.0) if i % 2 else None
                result = one_run(os.path.join(work, f'{layout}-{i:03d}'), layout, params,
                                 interrupt)
                results.append(result)
                how = f'SIGINT after {interrupt:.1f} s' if interrupt is not None else 'to the end'
                print(f'[soak] {layout} run {i + 1}/{args.runs} ({how}): exit {result["status"]}, '
                      f'{result["wall_s"]:.1f} s, killed at the stop: '
                      f'{", ".join(result["killed"]) or "none"}', flush=True)
            totals[layout] = results
    except KeyboardInterrupt:
        print('[soak] interrupted', file=sys.stderr)
        return 130
    finally:
        if not keep:
            import shutil
            shutil.rmtree(work, ignore_errors=True)
    bad = 0
    for layout, results in totals.items():
        killed = sum(len(r['killed']) for r in results)
        statuses: dict[str, int] = {}
        for r in results:
            statuses[str(r['status'])] = statuses.get(str(r['status']), 0) + 1
        unexpected = sum(n for s, n in statuses.items() if s not in ('0', '130'))
        bad += killed + unexpected
        print(f'[soak] {layout}: {len(results)} runs, exit statuses '
              f'{", ".join(f"{s} x{n}" for s, n in sorted(statuses.items()))}; '
              f'processes killed at their stop: {killed}')
    if keep:
        print(f'[soak] runs kept in {work}')
    return 0 if bad == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
