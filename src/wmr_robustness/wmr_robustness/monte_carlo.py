"""The Monte Carlo driver: a robustness study split into batches and run on dask.distributed.

``scripts/monte_carlo.sh --study FILE --out DIR [--samples N] [--trajectory NAME] [--scheduler ADDRESS]
[--workers N]``

Every (trajectory, scheme) pair of the study is split into batches of ``batch_size`` consecutive
samples; each batch is one Dask task that draws its samples from the study's seed
(``wmr_robustness.study``) and steps them together in the batch runner
(``wmr_robustness.batch``). Without ``--scheduler`` the tasks run on a ``LocalCluster`` of
``--workers`` processes (default: the number of cores); with ``--scheduler tcp://HOST:PORT`` on an
existing cluster (``dask scheduler`` and ``dask worker`` processes started in this workspace's
environment: README.md). A task that raises is retried (``RETRIES`` times), a task whose worker is
lost is run again elsewhere by the scheduler, and since a batch's numbers depend on the study, its
seed and its samples only, a rerun writes the same files bit for bit.

Writes into DIR:

* ``runs.csv``: one row per run -- trajectory, scheme, sample, every perturbation field, every
  figure of ``results.json`` (``wmr_analysis.metrics``) plus ``mlf_violations`` and the simulated
  time;
* ``summary.json``: per trajectory and scheme, the completion rate, the worst corner overshoot and
  the completion time (p50, p95, max), the limit violations and the MLF violations, and the study;
* ``distributions.png`` (worst overshoot and completion time per scheme) and
  ``overshoot_drivers.png`` (each run's worst overshoot against the perturbation whose rank
  correlation with it is the strongest, per trajectory and scheme).

Bad input (study file, scheme, a scheme the batch runner has no compiled implementation for, an
unreachable scheduler) is one line on stderr and exit status 2.
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import sys
import time

import numpy as np

from wmr_analysis.perturbation import FIELDS
from wmr_analysis.scenario import load_scenario
from wmr_common.params import ConfigError, default_config_dir

from .batch import BatchRunner, unsupported
from .study import Study, StudyError, load_study

RETRIES = 3
# Samples per task of a scenario the compiled runner cannot run (the scalar runner: seconds a run).
SCALAR_BATCH = 4
SCALAR_COST = 100  # a scalar run's wall time in compiled runs', for the time-left estimate
FIGURES = ('completed', 'completion_time_s', 'average_speed_mps', 'max_corner_overshoot_m',
           'rms_path_error_m', 'switch_count', 'mlf_condition_held', 'mlf_violations',
           'max_speed_mps', 'max_lateral_accel_mps2', 'max_angular_accel_radps2',
           'simulated_time_s', 'corner_overshoots_m')
COLUMNS = ('trajectory', 'scheme', 'sample') + FIELDS + FIGURES
LIMIT_FIGURES = {'max_speed': ('max_speed_mps', 'max_speed'),
                 'max_lateral_accel': ('max_lateral_accel_mps2', 'max_lateral_accel'),
                 'max_angular_accel': ('max_angular_accel_radps2', 'max_angular_accel')}


class BatchError(RuntimeError):
    """A batch failed on every try."""


def run_batch(cfg, study: Study, start: int, stop: int) -> list[dict]:
    """The rows of samples ``start`` to ``stop - 1`` of ``study`` run on scenario ``cfg`` (one Dask
    task): by the compiled batch runner, or, for a scenario it cannot run
    (:func:`~wmr_robustness.batch.unsupported`), by the scalar offline runner one sample after the
    other (the reference the batch runner equals bit for bit, about a hundred times slower)."""
    perturbations = study.samples_of(start, stop)
    if unsupported(cfg) is None:
        metrics = BatchRunner(cfg, perturbations).run().metrics
    else:
        metrics = [scalar_figures(cfg, p) for p in perturbations]
    rows = []
    for index, (p, figures) in enumerate(zip(perturbations, metrics)):
        row = {'trajectory': cfg.trajectory_name, 'scheme': cfg.scheme, 'sample': start + index}
        row.update(p.values())
        row.update({key: figures[key] for key in FIGURES})
        rows.append(row)
    return rows


def scalar_figures(cfg, perturbation) -> dict:
    """The figures of one perturbed run by the scalar offline runner, with the keys the batch
    runner gives: ``compute_metrics``'s, the count of switches that broke the MLF condition and
    the simulated time at the end."""
    from wmr_analysis.metrics import compute_metrics
    from wmr_analysis.offline_runner import simulate
    data = simulate(cfg, perturbation=perturbation).data
    figures = compute_metrics(data, cfg.scenario.goal_tolerance, cfg.scenario.corner_window)
    figures['mlf_violations'] = sum(1 for t in data.transitions if not t['mlf_held'])
    figures['simulated_time_s'] = float(data.t[-1])
    return figures


def batches(samples: int, size: int) -> list[tuple[int, int]]:
    return [(lo, min(lo + size, samples)) for lo in range(0, samples, size)]


def _cell(value) -> str:
    if value is None:
        return ''
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list):
        return ';'.join(repr(float(v)) for v in value)
    return str(value)


def write_csv(path: str, rows: list[dict]) -> None:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator='\n')
    writer.writerow(COLUMNS)
    for row in rows:
        writer.writerow([_cell(row[c]) for c in COLUMNS])
    with open(path, 'w', encoding='utf-8') as f:
        f.write(buffer.getvalue())


def _percentiles(values) -> dict:
    if not len(values):
        return {'p50': None, 'p95': None, 'max': None}
    values = np.asarray(values, dtype=float)
    return {'p50': float(np.percentile(values, 50)), 'p95': float(np.percentile(values, 95)),
            'max': float(values.max())}


def summarise(rows: list[dict], limits, tolerance: float) -> dict:
    """The summary of one trajectory and scheme's rows (see the module docstring)."""
    completed = [r for r in rows if r['completed']]
    violations = {}
    for name, (key, attr) in LIMIT_FIGURES.items():
        bound = getattr(limits, attr) * (1.0 + tolerance)
        violations[name] = sum(1 for r in rows if r[key] > bound)
    violations['any'] = sum(1 for r in rows if any(r[key] > getattr(limits, attr) * (1.0 + tolerance)
                                                   for key, attr in LIMIT_FIGURES.values()))
    return {
        'runs': len(rows),
        'completed': len(completed),
        'completion_rate': len(completed) / len(rows) if rows else None,
        'worst_overshoot_m': _percentiles([r['max_corner_overshoot_m'] for r in rows]),
        'completion_time_s': _percentiles([r['completion_time_s'] for r in completed]),
        'rms_path_error_m': _percentiles([r['rms_path_error_m'] for r in rows]),
        'limit_violations': violations,
        'mlf_violations': {'runs': sum(1 for r in rows if r['mlf_violations']),
                           'switches': int(sum(r['mlf_violations'] for r in rows)),
                           'of_switches': int(sum(r['switch_count'] for r in rows))},
    }


def rank_correlation(x, y) -> float:
    """Spearman's rank correlation (ranks by argsort; NaN when either is constant)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(x) < 3 or np.ptp(x) == 0.0 or np.ptp(y) == 0.0:
        return float('nan')
    rx = np.empty(len(x))
    rx[np.argsort(x, kind='stable')] = np.arange(len(x))
    ry = np.empty(len(y))
    ry[np.argsort(y, kind='stable')] = np.arange(len(y))
    return float(np.corrcoef(rx, ry)[0, 1])


def drivers(rows: list[dict], fields) -> list[tuple[str, float]]:
    """The perturbation fields by the strength of their rank correlation with the worst
    overshoot, strongest first."""
    overshoot = [r['max_corner_overshoot_m'] for r in rows]
    out = []
    for name in fields:
        rho = rank_correlation([r[name] for r in rows], overshoot)
        if not math.isnan(rho):
            out.append((name, rho))
    return sorted(out, key=lambda item: -abs(item[1]))


def write_figures(out: str, groups: dict, study: Study) -> list[str]:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    written = []
    trajectories, schemes = study.trajectories, study.schemes
    fig, axes = plt.subplots(len(trajectories), 2, figsize=(11, 3.4 * len(trajectories)),
                             squeeze=False)
    for i, trajectory in enumerate(trajectories):
        for scheme in schemes:
            rows = groups[trajectory, scheme]
            over = [100.0 * r['max_corner_overshoot_m'] for r in rows]
            done = [r['completion_time_s'] for r in rows if r['completed']]
            axes[i, 0].hist(over, bins=30, histtype='step', label=f'Scheme {scheme}')
            if done:
                axes[i, 1].hist(done, bins=30, histtype='step', label=f'Scheme {scheme} '
                                f'({len(done)}/{len(rows)} complete)')
        axes[i, 0].set_xlabel(f'{trajectory}: worst corner overshoot [cm]')
        axes[i, 1].set_xlabel(f'{trajectory}: completion time [s]')
        for ax in axes[i]:
            ax.set_ylabel('runs')
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3)
    fig.suptitle(f'{study.samples} perturbed plants per scheme and trajectory')
    fig.tight_layout()
    path = os.path.join(out, 'distributions.png')
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)

    fig, axes = plt.subplots(len(trajectories), len(schemes),
                             figsize=(5 * len(schemes), 3.6 * len(trajectories)), squeeze=False)
    for i, trajectory in enumerate(trajectories):
        for j, scheme in enumerate(schemes):
            rows = groups[trajectory, scheme]
            ranked = drivers(rows, study.varying())
            ax = axes[i, j]
            if ranked:
                name, rho = ranked[0]
                ok = [r for r in rows if r['completed']]
                bad = [r for r in rows if not r['completed']]
                ax.scatter([r[name] for r in ok], [100 * r['max_corner_overshoot_m'] for r in ok],
                           s=8, label='completed')
                if bad:
                    ax.scatter([r[name] for r in bad],
                               [100 * r['max_corner_overshoot_m'] for r in bad], s=12, marker='x',
                               color='tab:red', label='not completed')
                ax.set_xlabel(f'{name} (rank correlation {rho:+.2f})')
                ax.legend(fontsize=8)
            ax.set_ylabel('worst corner overshoot [cm]')
            ax.set_title(f'{trajectory}, Scheme {scheme}', fontsize=10)
            ax.grid(alpha=0.3)
    fig.tight_layout()
    path = os.path.join(out, 'overshoot_drivers.png')
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    return written


class Progress:
    """One line: runs done of the total, elapsed and estimated remaining wall time. The estimate
    weighs each run by its cost (``update``'s ``work``: a run of the scalar runner costs about a
    hundred of the compiled one's), so a study mixing both does not promise too early an end."""

    def __init__(self, total: int, stream=sys.stderr, work: float | None = None):
        self.total, self.done, self.stream = total, 0, stream
        self.work, self.work_done = (total if work is None else work), 0.0
        self.started = time.perf_counter()
        self.tty = hasattr(stream, 'isatty') and stream.isatty()

    def update(self, runs: int, work: float | None = None) -> None:
        self.done += runs
        self.work_done += runs if work is None else work
        elapsed = time.perf_counter() - self.started
        left = (elapsed / self.work_done * (self.work - self.work_done) if self.work_done
                else float('nan'))
        width = 30
        filled = int(width * self.done / self.total) if self.total else width
        line = (f'[monte_carlo] [{"#" * filled}{"." * (width - filled)}] {self.done}/{self.total} '
                f'runs, {elapsed:.0f} s elapsed, {left:.0f} s left')
        self.stream.write(('\r' + line) if self.tty else (line + '\n'))
        if self.tty and self.done >= self.total:
            self.stream.write('\n')
        self.stream.flush()


def run_study(study: Study, out: str, config_dir: str, client, log=print) -> dict:
    """Run ``study`` on the Dask ``client`` and write DIR's files; the summary."""
    from distributed import as_completed
    scenarios = {}
    for trajectory in study.trajectories:
        for scheme in study.schemes:
            scenarios[trajectory, scheme] = load_scenario(trajectory, scheme, config_dir)
    futures = {}
    # The study and the scenario travel with each task (a few kB), not scattered: scattered data
    # has no recipe, so a worker lost with it could leave the tasks that need it forgotten
    # (FutureCancelledError) instead of retried on another worker.
    for (trajectory, scheme), cfg in scenarios.items():
        scalar = unsupported(cfg) is not None
        size, cost = (SCALAR_BATCH, SCALAR_COST) if scalar else (study.batch_size, 1)
        for lo, hi in batches(study.samples, size):
            key = f'wmr-batch-{trajectory}-{scheme}-{lo}-{hi}-{time.time_ns()}'
            future = client.submit(run_batch, cfg, study, lo, hi, key=key,
                                   retries=RETRIES, pure=False)
            futures[future] = (hi - lo, (hi - lo) * cost)
    progress = Progress(sum(n for n, _ in futures.values()),
                        work=sum(w for _, w in futures.values()))
    rows = []
    for future in as_completed(list(futures)):
        try:
            rows.extend(future.result())
        except Exception as exc:  # the task failed RETRIES + 1 times
            raise BatchError(f'batch {future.key} failed {RETRIES + 1} times: '
                             f'{type(exc).__name__}: {exc}') from None
        progress.update(*futures[future])
    rows.sort(key=lambda r: (study.trajectories.index(r['trajectory']),
                             study.schemes.index(r['scheme']), r['sample']))
    os.makedirs(out, exist_ok=True)
    write_csv(os.path.join(out, 'runs.csv'), rows)
    groups = {key: [r for r in rows if (r['trajectory'], r['scheme']) == key] for key in scenarios}
    summary = {
        'study': {'file': study.path, 'samples': study.samples, 'seed': study.seed,
                  'batch_size': study.batch_size, 'limit_tolerance': study.limit_tolerance,
                  'schemes': list(study.schemes), 'trajectories': list(study.trajectories),
                  'perturbations': {k: d.describe() for k, d in study.distributions.items()}},
        'results': [],
    }
    for (trajectory, scheme), group in groups.items():
        entry = {'trajectory': trajectory, 'scheme': scheme}
        entry.update(summarise(group, scenarios[trajectory, scheme].limits, study.limit_tolerance))
        entry['overshoot_drivers'] = [{'perturbation': n, 'rank_correlation': rho}
                                      for n, rho in drivers(group, study.varying())[:3]]
        summary['results'].append(entry)
    with open(os.path.join(out, 'summary.json'), 'w', encoding='utf-8') as f:
        json.dump(summary, f, indent=2)
        f.write('\n')
    write_figures(out, groups, study)
    return summary


def table(summary: dict) -> str:
    """The summary as a markdown table."""
    lines = ['| trajectory | scheme | runs | completed | worst overshoot p50 / p95 / max [cm] | '
             'completion time p50 / p95 / max [s] | limit violations | MLF violations (runs) |',
             '|---|---|---|---|---|---|---|---|']

    def triple(d, scale=1.0, fmt='.1f'):
        if d['max'] is None:
            return 'n/a'
        return ' / '.join(format(scale * d[k], fmt) for k in ('p50', 'p95', 'max'))

    for e in summary['results']:
        lines.append(f"| {e['trajectory']} | {e['scheme']} | {e['runs']} | "
                     f"{100 * e['completion_rate']:.1f} % | {triple(e['worst_overshoot_m'], 100)} | "
                     f"{triple(e['completion_time_s'])} | {e['limit_violations']['any']} | "
                     f"{e['mlf_violations']['runs']} |")
    return '\n'.join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='monte_carlo', description='Run a robustness study '
                                     '(config/studies/*.yaml) on dask.distributed.')
    parser.add_argument('--study', required=True, help='the study file')
    parser.add_argument('--out', required=True, help='output directory')
    parser.add_argument('--samples', type=int, default=None,
                        help="samples per scheme and trajectory (overrides the study's)")
    parser.add_argument('--trajectory', action='append', default=None, metavar='NAME',
                        help="run only this trajectory of the study's (repeatable)")
    parser.add_argument('--scheduler', default=None, metavar='ADDRESS',
                        help='an existing Dask scheduler (tcp://HOST:PORT); default: a LocalCluster')
    parser.add_argument('--workers', type=int, default=None,
                        help='LocalCluster worker processes (default: the number of cores)')
    parser.add_argument('--config', default=None, help='config directory (default: $WMR_ROOT/config)')
    args = parser.parse_args(argv)

    def fail(message: str) -> int:
        print(f'monte_carlo: error: {message}', file=sys.stderr)
        return 2

    config_dir = args.config or default_config_dir()
    try:
        study = load_study(args.study, config_dir)
    except StudyError as exc:
        return fail(str(exc))
    if args.samples is not None and args.samples < 1:
        return fail(f'--samples must be >= 1 (got {args.samples})')
    for name in args.trajectory or ():
        if name not in study.trajectories:
            return fail(f"--trajectory {name}: not one of the study's trajectories "
                        f"({', '.join(study.trajectories)})")
    study = Study(study.path, study.schemes,
                  tuple(t for t in study.trajectories if t in (args.trajectory or study.trajectories)),
                  args.samples or study.samples, study.seed, study.batch_size,
                  study.limit_tolerance, study.distributions)
    if args.workers is not None and args.workers < 1:
        return fail(f'--workers must be >= 1 (got {args.workers})')
    try:
        for trajectory in study.trajectories:
            for scheme in study.schemes:
                reason = unsupported(load_scenario(trajectory, scheme, config_dir))
                if reason:
                    print(f'[monte_carlo] {reason}: its runs go through the scalar offline '
                          'runner, about a hundred times slower', file=sys.stderr)
    except ConfigError as exc:
        return fail(str(exc))
    if os.path.exists(args.out) and not os.path.isdir(args.out):
        return fail(f'--out {args.out} exists and is not a directory')

    from distributed import Client, LocalCluster
    cluster = None
    try:
        if args.scheduler:
            try:
                client = Client(args.scheduler, timeout='10s')
            except (OSError, TimeoutError) as exc:
                return fail(f'cannot reach the scheduler {args.scheduler} ({exc})')
        else:
            workers = args.workers or os.cpu_count() or 1
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        workers = len(client.scheduler_info()['workers'])
        total = study.samples * len(study.schemes) * len(study.trajectories)
        print(f'[monte_carlo] {total} runs ({study.samples} samples x {len(study.schemes)} schemes '
              f'x {len(study.trajectories)} trajectories) in batches of {study.batch_size} on '
              f'{workers} worker(s) at {client.scheduler.address}', file=sys.stderr)
        started = time.perf_counter()
        try:
            summary = run_study(study, args.out, config_dir, client)
        except BatchError as exc:
            print(f'monte_carlo: error: {exc}', file=sys.stderr)
            return 1
        wall = time.perf_counter() - started
        client.close()
    finally:
        if cluster is not None:
            cluster.close()
    print(table(summary))
    print(f'\n{total} runs in {wall:.1f} s wall; files in {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
