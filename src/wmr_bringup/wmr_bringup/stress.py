"""The recorder under load (``scripts/stress.sh``): N real-time runs of the short polyline at a
given control rate, beside K busy processes and a writer filling the page cache; per topic, what
was published, recorded and lost, and why.

    python -m wmr_bringup.stress [--runs N] [--rate HZ] [--hogs K] [--layout L] [--out DIR]

Each run is ``ros2 run wmr_bringup run --realtime-factor 1`` (Scheme 1, the polyline (0, 0),
(1, 0), (1, 1)) with ``control_period`` 1/HZ (``--params-file``), on this process's ROS domain.
The load, for the whole series: K processes that spin on the CPU, and one that writes a file of
up to 256 MiB in the run directory over and over without syncing it, so that the kernel's
write-back of dirty pages competes with the recorder's writes. The load is stopped and the file
removed at the end, also after Ctrl-C.

Per run one line (exit status, wall time, deadline misses, and each published topic: published /
recorded / lost, with the reason of any gap), then the totals per layout. Exit status 0 when no
message was lost in any run (every published topic's gap 0, nothing reported lost by DDS); 1
otherwise or when a run left no run.json; 2 bad arguments; 130 Ctrl-C (the current run is stopped
as the bring-up stops one, and what was done is printed).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from typing import Sequence

from .soak import SHORT_PATH
from .spec import LAYOUTS

SUBSTEP = 0.0005          # s, config/plant.yaml physics_substep: the period must be a multiple
RUN_TIMEOUT = 600.0       # s of wall time for one run, then it is stopped
IO_FILE_BYTES = 256 * 1024 * 1024
HOG = 'while True:\n    pass\n'
IO_WRITER = '''
import os, sys
path, size = sys.argv[1], int(sys.argv[2])
block = os.urandom(1 << 20)
while True:
    with open(path, 'wb') as f:
        for _ in range(size >> 20):
            f.write(block)
    os.remove(path)
'''


class UsageError(Exception):
    """A bad argument: one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog='scripts/stress.sh', allow_abbrev=False, description=__doc__.split('\n\n')[0])
    p.add_argument('--runs', default='1', metavar='N', help='runs per layout (default 1)')
    p.add_argument('--rate', default='500', metavar='HZ',
                   help='control rate (default 500); 1/HZ must be a whole number of the plant\'s '
                   f'{SUBSTEP * 1e3:g} ms physics substeps')
    p.add_argument('--hogs', default='2', metavar='K', help='busy processes beside the graph '
                   '(default 2)')
    p.add_argument('--layout', choices=LAYOUTS, action='append',
                   help='composed or processes (repeatable; default: composed)')
    p.add_argument('--no-io', action='store_true', help='without the page-cache writer')
    p.add_argument('--out', default=None, metavar='DIR',
                   help='keep the runs in DIR (a new or empty directory; default: a temporary one, '
                   'removed at the end)')
    return p


def _whole(text: str, option: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < low:
        raise UsageError(f'{option} must be a whole number >= {low} (got {text!r})')
    return value


def check(args) -> None:
    args.runs = _whole(args.runs, '--runs', 1)
    args.hogs = _whole(args.hogs, '--hogs', 0)
    try:
        args.rate = float(args.rate)
    except ValueError:
        raise UsageError(f'--rate must be a number of Hz (got {args.rate!r})') from None
    if not args.rate > 0:
        raise UsageError(f'--rate must be > 0 (got {args.rate:g})')
    substeps = 1.0 / args.rate / SUBSTEP
    if abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
        raise UsageError(f'--rate {args.rate:g}: the period {1e3 / args.rate:g} ms is not a whole '
                         f'number of {SUBSTEP * 1e3:g} ms substeps (e.g. 2000, 1000, 500, 400, '
                         '250)')
    args.period = round(substeps) * SUBSTEP
    if args.out and os.path.exists(args.out) and (not os.path.isdir(args.out)
                                                  or os.listdir(args.out)):
        raise UsageError(f'--out {args.out!r} exists and is not an empty directory')
    args.layout = args.layout or ['composed']


class Load:
    """The busy processes and the page-cache writer."""

    def __init__(self, hogs: int, io_dir: str | None):
        self.processes: list[subprocess.Popen] = []
        self.io_file = None
        for _ in range(hogs):
            self.processes.append(subprocess.Popen([sys.executable, '-c', HOG],
                                                   start_new_session=True))
        if io_dir is not None:
            self.io_file = os.path.join(io_dir, 'stress-io.bin')
            free = shutil.disk_usage(io_dir).free
            size = max(1 << 20, min(IO_FILE_BYTES, free // 4) >> 20 << 20)
            self.processes.append(subprocess.Popen(
                [sys.executable, '-c', IO_WRITER, self.io_file, str(size)],
                start_new_session=True))

    def stop(self) -> None:
        for p in self.processes:
            if p.poll() is None:
                p.kill()
        for p in self.processes:
            p.wait()
        if self.io_file and os.path.exists(self.io_file):
            os.remove(self.io_file)


def one_run(out: str, layout: str, params: tuple[str, ...]) -> dict:
    """One real-time run; its exit status, wall time and run.json (None if none was written)."""
    command = [sys.executable, '-m', 'wmr_bringup.run', '--trajectory', 'polyline', '--scheme',
               '1', '--out', out, '--layout', layout, '--realtime-factor', '1']
    for path in params:
        command += ['--params-file', path]
    started = time.monotonic()
    interrupted = False
    with open(out + '.log', 'w', encoding='utf-8') as log:
        process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL, start_new_session=True)
        try:
            status = process.wait(timeout=RUN_TIMEOUT)
        except (KeyboardInterrupt, subprocess.TimeoutExpired) as exc:
            interrupted = isinstance(exc, KeyboardInterrupt)
            process.send_signal(signal.SIGINT)  # the bring-up stops its graph in order
            while True:
                try:
                    status = process.wait()
                    break
                except KeyboardInterrupt:
                    continue  # a second Ctrl-C: the stop is under way
    record = None
    try:
        with open(os.path.join(out, 'run.json'), encoding='utf-8') as f:
            record = json.load(f)
    except (OSError, ValueError):
        pass
    return {'status': status, 'wall_s': time.monotonic() - started, 'record': record,
            'interrupted': interrupted}


PLANT_TOPICS = ('clock', 'odom', 'wheel_states')  # the topics the plant counts as it publishes


def published_topics(record: dict | None) -> dict[str, dict]:
    """The plant's topics of a run.json (``published`` None where the plant's report is missing:
    a loop killed at its stop)."""
    if not record:
        return {}
    return {t: row for t, row in record.get('topics', {}).items()
            if row.get('published') is not None or t.rsplit('/', 1)[-1] in PLANT_TOPICS}


def losses(record: dict | None) -> int:
    """Messages missing from the bag over the plant's topics (the gap, or what DDS reported lost
    where larger); without the plant's count, what the recorder saw go missing (its sequence
    gaps), or -1 when that is 0 and so nothing can be said of the end of the run."""
    rows = published_topics(record)
    if not rows:
        return -1
    total, unknown = 0, False
    for row in rows.values():
        if row.get('gap') is None:
            seen = (row.get('skipped') or 0) + (row.get('lost') or 0)
            total += seen
            unknown = unknown or seen == 0
        else:
            total += max(row['gap'], row.get('lost') or 0, 0)
    return -1 if unknown and total == 0 else total


def run_line(layout: str, i: int, runs: int, result: dict) -> str:
    record = result['record']
    head = (f'[stress] {layout} run {i + 1}/{runs}: exit {result["status"]}, '
            f'{result["wall_s"]:.1f} s')
    if record is None:
        return head + ', no run.json (see its log)'
    parts = [f'{record.get("deadline_misses")} deadline misses of {record.get("steps")} steps'
             if record.get('steps') is not None else "no plant report (the loop's process was "
             f"{'killed at its stop' if _loop_killed(record) else 'stopped before it wrote one'})"]
    for topic, row in published_topics(record).items():
        published = '?' if row['published'] is None else row['published']
        text = f'{topic} {published}/{row["recorded"]}/{row.get("lost")}'
        if row.get('gap') or row.get('lost') or row.get('skipped'):
            text += (f' (gap {row.get("gap")}, skipped {row.get("skipped")}: '
                     f'{row.get("reason") or "no reason known"})')
        elif row['published'] is None:
            text += f' (skipped {row.get("skipped")})'
        parts.append(text)
    return head + ', ' + ', '.join(parts)


def _loop_killed(record: dict) -> bool:
    return any(p.get('killed') for name, p in record.get('processes', {}).items()
               if name in ('loop', 'plant'))


def summary_lines(layout: str, results: list[dict]) -> list[str]:
    totals: dict[str, list[int]] = {}
    for result in results:
        for topic, row in published_topics(result['record']).items():
            t = totals.setdefault(topic, [0, 0, 0])
            t[0] += row['published'] or 0  # None: not reported
            t[1] += row['recorded'] or 0
            t[2] += row.get('lost') or 0
    bad = sum(1 for r in results if losses(r['record']) != 0)
    lines = [f'[stress] {layout}: {len(results)} runs, {bad} with messages lost or not counted'
             + ('' if not totals else ' (published / recorded / lost by DDS: ' + ', '.join(
                 f'{t} {p}/{r}/{lost}' for t, (p, r, lost) in totals.items()) + ')')]
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = parser().parse_args(argv)
        check(args)
    except UsageError as exc:
        print(f'stress: error: {exc} (--help: the usage)', file=sys.stderr)
        return 2
    keep = args.out is not None
    work = os.path.abspath(args.out) if keep else tempfile.mkdtemp(prefix='wmr-stress-')
    os.makedirs(work, exist_ok=True)
    params = os.path.join(work, 'stress.yaml')
    with open(params, 'w', encoding='utf-8') as f:
        f.write(SHORT_PATH + f'/**:\n  ros__parameters:\n    control_period: {args.period!r}\n')
    print(f'[stress] {args.runs} run(s) per layout ({", ".join(args.layout)}) at {args.rate:g} Hz '
          f'in real time, {args.hogs} busy process(es)'
          + ('' if args.no_io else ', a writer filling the page cache') + f'; runs in {work}',
          flush=True)
    load = None
    done: dict[str, list[dict]] = {}
    interrupted = False
    try:
        load = Load(args.hogs, None if args.no_io else work)
        for layout in args.layout:
            done[layout] = []
            for i in range(args.runs):
                result = one_run(os.path.join(work, f'{layout}-{i:03d}'), layout, (params,))
                done[layout].append(result)
                print(run_line(layout, i, args.runs, result), flush=True)
                if result['interrupted']:
                    raise KeyboardInterrupt
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if load is not None:
            load.stop()
    for layout, results in done.items():
        for line in summary_lines(layout, results):
            print(line)
    if keep:
        print(f'[stress] runs kept in {work}')
    else:
        shutil.rmtree(work, ignore_errors=True)
    if interrupted:
        runs = sum(len(r) for r in done.values())
        print(f'[stress] interrupted: {runs} run(s) done (the last one stopped)', file=sys.stderr)
        return 130
    bad = sum(1 for results in done.values() for r in results if losses(r['record']) != 0)
    return 0 if bad == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
