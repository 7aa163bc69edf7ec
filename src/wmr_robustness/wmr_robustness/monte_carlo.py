"""The Monte Carlo driver: a robustness study split into batches and run on dask.distributed.

``scripts/monte_carlo.sh --study FILE --out DIR [--samples N] [--trajectory NAME] [--scheduler ADDRESS]
[--workers N] [--config DIR] [--params-file FILE ...]``; ``scripts/monte_carlo.sh --resume DIR
[--scheduler ADDRESS] [--workers N]``. ``--params-file`` (a variant, a tuned ``best.yaml``) is read
after the config files by every run, as the nodes and the offline runner read it.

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

Ctrl-C (SIGINT) or SIGTERM writes the finished runs -- ``runs.csv``, the figures and a
``summary.json`` with ``"partial": true``, ``runs_done`` and ``runs_total`` -- shuts the cluster
down (:class:`Signals`, :func:`_stop_local_workers`), says so in one line and exits 130 (143).
``--resume DIR`` reads the study from ``DIR/summary.json`` and the finished rows from
``DIR/runs.csv`` (:func:`read_rows`), runs only the batches whose rows are missing (a batch is
identified by trajectory, scheme and sample range, :func:`plan`), and writes the complete files.

Bad input (study file, scheme, parameter file, an output folder that holds files or cannot be
written, an unreachable scheduler) is one line on stderr and exit status 2, before a LocalCluster
starts. A scheme whose controller kind has no compiled step runs through the scalar offline runner,
with one line that says so.
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import logging
import math
import os
import signal
import sys
import time
from typing import Any, Sequence

import numpy as np

from wmr_scenario.perturbation import FIELDS
from wmr_scenario.scenario import load_scenario
from wmr_common.outdir import OutputDirError, check_output_dir
from wmr_common.params import ConfigError, default_config_dir

from .batch import BatchRunner, unsupported
from .study import Study, StudyError, load_study

RETRIES = 3
# Samples per task of a scenario the compiled runner cannot run (the scalar runner: seconds a run).
SCALAR_BATCH = 4
SCALAR_COST = 100  # a scalar run's wall time in compiled runs', for the time-left estimate
POLL = 0.2  # s between two looks at a signal while the tasks run
FIGURES = ('completed', 'completion_time_s', 'average_speed_mps', 'max_corner_overshoot_m',
           'rms_path_error_m', 'switch_count', 'mlf_condition_held', 'mlf_violations',
           'max_speed_mps', 'max_lateral_accel_mps2', 'max_angular_accel_radps2',
           'measured_max_speed_mps', 'measured_max_lateral_accel_mps2',
           'measured_max_angular_accel_radps2', 'simulated_time_s', 'corner_overshoots_m')
COLUMNS = ('trajectory', 'scheme', 'sample') + FIELDS + FIGURES
# each limit: the figure of the true motion that it bounds (what the limits are judged on), and
# config/robot.yaml's name of it
LIMIT_FIGURES = {'max_speed': ('max_speed_mps', 'max_speed'),
                 'max_lateral_accel': ('max_lateral_accel_mps2', 'max_lateral_accel'),
                 'max_angular_accel': ('max_angular_accel_radps2', 'max_angular_accel')}
MEASURED = 'measured_'  # the same figure of the measured twist: MEASURED + its key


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
    from wmr_scenario.offline_runner import simulate
    data = simulate(cfg, perturbation=perturbation).data
    figures = compute_metrics(data, cfg.scenario)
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
    def violations_of(prefix: str) -> dict:
        out = {}
        for name, (key, attr) in LIMIT_FIGURES.items():
            bound = getattr(limits, attr) * (1.0 + tolerance)
            out[name] = sum(1 for r in rows if r[prefix + key] > bound)
        out['any'] = sum(1 for r in rows if any(r[prefix + key] > getattr(limits, attr)
                                                * (1.0 + tolerance)
                                                for key, attr in LIMIT_FIGURES.values()))
        return out

    violations = violations_of('')
    return {
        'runs': len(rows),
        'completed': len(completed),
        'completion_rate': len(completed) / len(rows) if rows else None,
        'worst_overshoot_m': _percentiles([r['max_corner_overshoot_m'] for r in rows]),
        'completion_time_s': _percentiles([r['completion_time_s'] for r in completed]),
        'rms_path_error_m': _percentiles([r['rms_path_error_m'] for r in rows]),
        'limit_violations': violations,
        'measured_limit_violations': violations_of(MEASURED),
        'angular_accel_radps2': _percentiles([r['max_angular_accel_radps2'] for r in rows]),
        'measured_angular_accel_radps2': _percentiles([r[MEASURED + 'max_angular_accel_radps2']
                                                       for r in rows]),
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


def write_figures(out: str, groups: dict, study: Study, partial: str = '',
                  alphas: dict | None = None) -> list[str]:
    """distributions.png and overshoot_drivers.png; ``partial``: a note for an interrupted study's
    title; ``alphas``: the angular-acceleration limit of each trajectory's runs (drawn)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator
    written = []
    trajectories, schemes = study.trajectories, study.schemes
    fig, axes = plt.subplots(len(trajectories), 3, figsize=(16, 3.4 * len(trajectories)),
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
            line = axes[i, 2].hist([r['max_angular_accel_radps2'] for r in rows], bins=30,
                                   histtype='step', label=f'Scheme {scheme}, true')[2][0]
            axes[i, 2].hist([r[MEASURED + 'max_angular_accel_radps2'] for r in rows], bins=30,
                            histtype='step', linestyle='--', color=line.get_edgecolor(),
                            label=f'Scheme {scheme}, measured')
        alpha = (alphas or {}).get(trajectory)
        if alpha is not None:
            axes[i, 2].axvline(alpha, color='black', linewidth=0.8, label='the limit')
        axes[i, 0].set_xlabel(f'{trajectory}: worst corner overshoot [cm]')
        axes[i, 1].set_xlabel(f'{trajectory}: completion time [s]')
        axes[i, 2].set_xlabel(f"{trajectory}: largest |omega'| [rad/s^2], true and measured")
        for ax in axes[i]:
            ax.set_ylabel('runs')
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts of runs
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=8)
            ax.grid(alpha=0.3)
    fig.suptitle(f'{study.samples} perturbed plants per scheme and trajectory{partial}')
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
    """One line per finished task: runs done of the total, elapsed wall time, and the time left.

    The time left is measured, not extrapolated from the start: each task reports its own wall
    time, and the first task of each kind (compiled or scalar) in a worker process is warm-up (it
    imports, loads or compiles the kernel) and is left out. The time left is the remaining runs of
    each kind at the measured seconds per run of warm tasks of that kind, shared by the workers;
    a kind not measured yet is costed from the other at ``SCALAR_COST`` compiled runs per scalar
    run. Until a warm task has finished, the line says "estimating"."""

    def __init__(self, total: int, workers: int, remaining: dict[bool, int] | None = None,
                 stream=sys.stderr, done: int = 0):
        self.total, self.done, self.workers, self.stream = total, done, max(1, workers), stream
        self.remaining = dict(remaining or {False: total - done})  # scalar? -> runs to go
        self.measured: dict[bool, list[float]] = {False: [0.0, 0], True: [0.0, 0]}
        self.started = time.perf_counter()
        self.tty = hasattr(stream, 'isatty') and stream.isatty()

    def seconds_left(self) -> float | None:
        per_run: dict[bool, Any] = {kind: (seconds / runs if runs else None)  # None: not measured yet
                                    for kind, (seconds, runs) in self.measured.items()}
        if per_run[False] is None and per_run[True] is None:
            return None
        if per_run[False] is None:
            per_run[False] = per_run[True] / SCALAR_COST
        if per_run[True] is None:
            per_run[True] = per_run[False] * SCALAR_COST
        return sum(n * per_run[kind] for kind, n in self.remaining.items()) / self.workers

    def update(self, runs: int, scalar: bool = False, seconds: float | None = None,
               warm: bool = False) -> None:
        """``runs`` finished in one task of ``seconds`` wall time (``warm``: not its worker's first
        of that kind)."""
        self.done += runs
        self.remaining[scalar] = max(0, self.remaining.get(scalar, 0) - runs)
        if warm and seconds is not None:
            self.measured[scalar][0] += seconds
            self.measured[scalar][1] += runs
        elapsed = time.perf_counter() - self.started
        seconds_left = self.seconds_left()
        left = 'time left: estimating' if seconds_left is None else f'{seconds_left:.0f} s left'
        width = 30
        filled = int(width * self.done / self.total) if self.total else width
        line = (f'[monte_carlo] [{"#" * filled}{"." * (width - filled)}] {self.done}/{self.total} '
                f'runs, {elapsed:.0f} s elapsed, {left}')
        self.stream.write(('\r' + line) if self.tty else (line + '\n'))
        if self.tty and self.done >= self.total:
            self.stream.write('\n')
        self.stream.flush()

    def end_line(self) -> None:
        """Ends a progress line left open on a terminal (before an interruption's message)."""
        if self.tty and self.done < self.total:
            self.stream.write('\n')
            self.stream.flush()


_WARM: set[bool] = set()  # in a worker process: the kinds (scalar?) it has run a task of


def run_task(cfg, study: Study, start: int, stop: int):
    """One Dask task: :func:`run_batch`'s rows, the task's wall time, and whether this worker
    process had run a task of the same kind before (False: the time includes the warm-up)."""
    scalar = unsupported(cfg) is not None
    warm = scalar in _WARM
    started = time.perf_counter()
    rows = run_batch(cfg, study, start, stop)
    _WARM.add(scalar)
    return rows, time.perf_counter() - started, warm


class Interrupted(BaseException):
    """SIGINT or SIGTERM reached the study (``signum``). Like KeyboardInterrupt, not an
    Exception: no ``except Exception`` on the way (a task's failure, Dask's own) takes it."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class Signals:
    """SIGINT and SIGTERM for a command: the first one is recorded (``signum``) and the command
    polls it (:meth:`check`, every ``POLL`` s while its tasks run) and stops; later ones change
    nothing (a second Ctrl-C does not cut the writing of the files or the shutdown short).

    The handler does not raise: the signal may land while the main thread runs a callback of the
    garbage collector (distributed installs one), where an exception raised by the handler is
    printed as "Exception ignored" and lost -- and with it the interruption."""

    def __init__(self):
        self.signum: int | None = None
        self.previous = {sig: signal.signal(sig, self._on_signal)
                         for sig in (signal.SIGINT, signal.SIGTERM)}

    def restore(self) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)

    def _on_signal(self, signum, _frame):
        self.signum = self.signum or signum

    def check(self) -> None:
        """Raise :class:`Interrupted` once a signal has come."""
        if self.signum is not None:
            raise Interrupted(self.signum)


def wait_some(futures, signals: Signals) -> list:
    """The futures of ``futures`` that have finished, once one has; :class:`Interrupted` as soon
    as a signal has come (looked at every ``POLL`` s)."""
    from distributed import TimeoutError as DaskTimeout
    from distributed import wait
    while True:
        signals.check()
        try:
            return list(wait(list(futures), timeout=POLL, return_when='FIRST_COMPLETED').done)
        except DaskTimeout:
            continue


class _SigintIgnored:
    """SIGINT ignored while the LocalCluster spawns its worker processes: they inherit the
    disposition and keep it (Python installs its KeyboardInterrupt handler only where SIGINT is
    not ignored), so a terminal's Ctrl-C, sent to the whole process group, stops this process
    alone, which then ends the workers in order. A Ctrl-C in these few seconds is lost; SIGTERM
    is recorded throughout."""

    def __enter__(self):
        self.previous = signal.signal(signal.SIGINT, signal.SIG_IGN)

    def __exit__(self, *exc):
        signal.signal(signal.SIGINT, self.previous)


def _stop_local_workers(cluster) -> None:
    """End the worker processes of a LocalCluster at once: a compiled batch holds the GIL for
    its whole length, so a worker asked to close would not answer before its batch ends (Dask
    would wait 4 s, warn and kill it). Each nanny is told first that its worker goes for good
    (no restart); the process then gets SIGTERM, which it leaves at its default action."""
    deadline = time.monotonic() + 5.0
    while cluster.scheduler.tasks and time.monotonic() < deadline:  # none to be lost or rerun
        time.sleep(0.02)
    for nanny in list(getattr(cluster, 'workers', {}).values()):
        nanny.close_gracefully(reason='monte_carlo interrupted')
        pid = nanny.pid
        if pid:
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass


class SchedulerUnreachable(Exception):
    """The scheduler given does not answer (one line)."""


class Cluster:
    """The Dask client of a command (``with Cluster(address, workers) as cluster``:
    ``cluster.client``): a client of the scheduler at ``address`` (SchedulerUnreachable if it does
    not answer within 10 s), else of a LocalCluster of ``workers`` single-threaded processes
    (default: one per core), started with SIGINT ignored (:class:`_SigintIgnored`). Its scheduler's
    HTTP server (distributed starts one even without a dashboard) takes a free port: on its
    default, 8787, a second study at once would warn that the port is taken.
    ``interrupt()``: the command was interrupted -- distributed's teardown noise muted, a
    LocalCluster's workers ended at once (:func:`_stop_local_workers`); the exit closes what is
    left."""

    def __init__(self, address: str | None, workers: int | None):
        self.address, self.workers = address, workers
        self.cluster = self.client = None

    def __enter__(self):
        from distributed import Client, LocalCluster
        if self.address:
            try:
                self.client = Client(self.address, timeout='10s')
            except (OSError, TimeoutError) as exc:
                raise SchedulerUnreachable(f'cannot reach the scheduler {self.address} ({exc})') \
                    from None
        else:
            with _SigintIgnored():
                self.cluster = LocalCluster(n_workers=self.workers or os.cpu_count() or 1,
                                            threads_per_worker=1, processes=True,
                                            dashboard_address=':0')
            self.client = Client(self.cluster)
        return self

    def interrupt(self) -> None:
        # the teardown of an interrupted command closes comms in flight, which distributed logs
        # at INFO with their tracebacks: only its errors are news now
        logging.getLogger('distributed').setLevel(logging.ERROR)
        if self.cluster is not None and self.client is not None:
            self.client.close()  # the scheduler forgets this client's tasks, done or running
            self.client = None
            _stop_local_workers(self.cluster)

    def __exit__(self, *exc) -> None:
        if self.cluster is not None and self.client is not None:
            # A LocalCluster's close can meet a worker's heartbeat in flight, which the worker
            # logs as an error with its traceback (dask/distributed#7105): the work is done, so
            # the workers, whose errors during the run were shown, are muted for their teardown.
            try:
                self.client.run(_mute_teardown)
            except Exception:  # noqa: BLE001 -- a worker already gone: nothing to mute
                pass
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def _mute_teardown() -> None:
    """Run on each worker of a LocalCluster before it closes (:meth:`Cluster.__exit__`)."""
    logging.getLogger('distributed').setLevel(logging.CRITICAL)


def params_record(paths: Sequence[str]) -> list[dict]:
    """The ``--params-file`` files as summary.json records them, read once: each absolute path with
    the SHA-256 of its text, so that a resume can tell that it runs what the first runs ran."""
    record = []
    for path in paths:
        try:
            with open(path, 'rb') as f:
                digest = hashlib.sha256(f.read()).hexdigest()
        except OSError as exc:
            raise _Fail(f'parameter file {path}: cannot read it ({exc.strerror})') from None
        record.append({'path': os.path.abspath(path), 'sha256': digest})
    return record


def study_record(study: Study, config_dir: str, params: Sequence[dict] = ()) -> dict:
    """The study as summary.json records it (and ``--resume`` checks it against); ``params``:
    :func:`params_record`'s."""
    return {'file': study.path, 'config': os.path.abspath(config_dir), 'params_files': list(params),
            'samples': study.samples,
            'seed': study.seed, 'batch_size': study.batch_size,
            'limit_tolerance': study.limit_tolerance, 'schemes': list(study.schemes),
            'trajectories': list(study.trajectories),
            'perturbations': {k: d.describe() for k, d in study.distributions.items()}}


def plan(study: Study, scenarios: dict) -> list[tuple[str, str, int, int, bool]]:
    """Every task of the study: (trajectory, scheme, first sample, stop, scalar?). A scenario the
    compiled runner cannot run is cut into ``SCALAR_BATCH`` samples a task."""
    tasks = []
    for (trajectory, scheme), cfg in scenarios.items():
        scalar = unsupported(cfg) is not None
        size = SCALAR_BATCH if scalar else study.batch_size
        tasks += [(trajectory, scheme, lo, hi, scalar) for lo, hi in batches(study.samples, size)]
    return tasks


def run_tasks(tasks, scenarios: dict, study: Study, client, rows: list, signals: Signals,
              workers: int, done: int) -> None:
    """Run ``tasks`` on ``client``, appending each finished task's rows to ``rows`` (so that an
    :class:`Interrupted` leaves the finished ones there)."""
    futures = {}
    # The study and the scenario travel with each task (a few kB), not scattered: scattered data
    # has no recipe, so a worker lost with it could leave the tasks that need it forgotten
    # (FutureCancelledError) instead of retried on another worker.
    for trajectory, scheme, lo, hi, scalar in tasks:
        key = f'wmr-batch-{trajectory}-{scheme}-{lo}-{hi}-{time.time_ns()}'
        future = client.submit(run_task, scenarios[trajectory, scheme], study, lo, hi, key=key,
                               retries=RETRIES, pure=False)
        futures[future] = (hi - lo, scalar)
    every = list(futures)
    remaining = {False: 0, True: 0}
    for n, scalar in futures.values():
        remaining[scalar] += n
    progress = Progress(done + sum(remaining.values()), workers, remaining, done=done)
    try:
        while futures:
            for future in wait_some(futures, signals):
                try:
                    task_rows, seconds, warm = future.result()
                except Exception as exc:  # the task failed RETRIES + 1 times
                    raise BatchError(f'batch {future.key} failed {RETRIES + 1} times: '
                                     f'{type(exc).__name__}: {exc}') from None
                future.release()  # its rows are here now: the worker's copy can go
                rows.extend(task_rows)
                n, scalar = futures.pop(future)
                progress.update(n, scalar, seconds, warm)
    except Interrupted:
        progress.end_line()
        # Forget every task at the scheduler (those running and those done alike), so that
        # ending the workers loses nothing it would recompute or warn about.
        client.cancel(every)
        raise
    finally:
        futures.clear()
        every.clear()


def write_outputs(out: str, rows: list[dict], study: Study, scenarios: dict, config_dir: str,
                  total: int, params: Sequence[dict] = ()) -> dict:
    """runs.csv, summary.json and the figures of ``rows`` (sorted); the summary, marked partial
    when ``rows`` holds fewer than ``total`` runs."""
    rows.sort(key=lambda r: (study.trajectories.index(r['trajectory']),
                             study.schemes.index(r['scheme']), r['sample']))
    os.makedirs(out, exist_ok=True)
    write_csv(os.path.join(out, 'runs.csv'), rows)
    groups = {key: [r for r in rows if (r['trajectory'], r['scheme']) == key] for key in scenarios}
    summary: dict[str, Any] = {'study': study_record(study, config_dir, params),
                               'partial': len(rows) < total, 'runs_done': len(rows), 'runs_total': total,
                               'results': []}
    for (trajectory, scheme), group in groups.items():
        entry = {'trajectory': trajectory, 'scheme': scheme}
        entry.update(summarise(group, scenarios[trajectory, scheme].limits, study.limit_tolerance))
        entry['overshoot_drivers'] = [{'perturbation': n, 'rank_correlation': rho}
                                      for n, rho in drivers(group, study.varying())[:3]]
        summary['results'].append(entry)
    with open(os.path.join(out, 'summary.json'), 'w', encoding='utf-8') as f:
        json.dump(summary, f, indent=2)
        f.write('\n')
    write_figures(out, groups, study, f" (interrupted: {len(rows)} of {total} runs)"
                  if summary['partial'] else '',
                  {t: cfg.limits.max_angular_accel for (t, _), cfg in scenarios.items()})
    return summary


def read_rows(path: str) -> list[dict]:
    """The rows of a runs.csv as :func:`run_batch` gave them (the inverse of :func:`_cell`: a
    float is written by repr, so it reads back exactly)."""
    def value(column, cell):
        if column in ('trajectory', 'scheme'):
            return cell
        if column == 'corner_overshoots_m':
            return [float(v) for v in cell.split(';')] if cell else []
        if cell == '':
            return None
        if cell in ('true', 'false'):
            return cell == 'true'
        return int(cell) if cell.lstrip('-').isdigit() else float(cell)

    with open(path, newline='', encoding='utf-8') as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if tuple(header or ()) != COLUMNS:
            raise ValueError('its columns are not those of this version of monte_carlo')
        return [{c: value(c, cell) for c, cell in zip(COLUMNS, line)} for line in reader]


def table(summary: dict) -> str:
    """The summary as a markdown table; the limit violations say which limit was broken."""
    lines = ['| trajectory | scheme | runs | completed | worst overshoot p50 / p95 / max [cm] | '
             'completion time p50 / p95 / max [s] | limit violations (runs) | '
             "as measured (runs) | max \\|omega'\\| p50 / max, true / measured [rad/s^2] | "
             'MLF violations (runs) |',
             '|---|---|---|---|---|---|---|---|---|---|']

    def triple(d, scale=1.0, fmt='.1f'):
        if d['max'] is None:
            return 'n/a'
        return ' / '.join(format(scale * d[k], fmt) for k in ('p50', 'p95', 'max'))

    def pair(d):
        return 'n/a' if d['max'] is None else f"{d['p50']:.1f} / {d['max']:.1f}"

    def limits(v):
        broken = [f'{LIMIT_NAMES[name]} {v[name]}' for name in LIMIT_FIGURES if v[name]]
        return f"{v['any']} ({', '.join(broken)})" if broken else '0'

    for e in summary['results']:
        rate = 'n/a' if e['completion_rate'] is None else f"{100 * e['completion_rate']:.1f} %"
        lines.append(f"| {e['trajectory']} | {e['scheme']} | {e['runs']} | {rate} | "
                     f"{triple(e['worst_overshoot_m'], 100)} | {triple(e['completion_time_s'])} | "
                     f"{limits(e['limit_violations'])} | "
                     f"{limits(e['measured_limit_violations'])} | "
                     f"{pair(e['angular_accel_radps2'])} / "
                     f"{pair(e['measured_angular_accel_radps2'])} | "
                     f"{e['mlf_violations']['runs']} |")
    return '\n'.join(lines)


LIMIT_NAMES = {'max_speed': 'speed', 'max_lateral_accel': 'lateral accel',
               'max_angular_accel': 'angular accel'}


class _Fail(Exception):
    """Bad input: one line, exit status 2."""


def _load_resume(folder: str):
    """The study, config directory, parameter files (:func:`params_record`) and finished rows of the
    interrupted study in ``folder``."""
    path = os.path.join(folder, 'summary.json')
    try:
        with open(path, encoding='utf-8') as f:
            summary = json.load(f)
        recorded = summary['study']
        partial = summary['partial']
    except OSError as exc:
        raise _Fail(f'--resume {folder}: cannot read {path} ({exc.strerror})') from None
    except (ValueError, KeyError, TypeError) as exc:
        raise _Fail(f'--resume {folder}: {path} is not the summary of a study '
                    f'({type(exc).__name__}: {exc})') from None
    try:
        config_dir = recorded['config']
        paths = [entry['path'] for entry in recorded.get('params_files', [])]
        base = load_study(recorded['file'], config_dir)
        study = Study(base.path, base.schemes, tuple(recorded['trajectories']),
                      int(recorded['samples']), base.seed, base.batch_size, base.limit_tolerance,
                      base.distributions)
    except StudyError as exc:
        raise _Fail(f'--resume {folder}: {exc}') from None
    except (KeyError, TypeError, ValueError) as exc:
        raise _Fail(f'--resume {folder}: {path} does not record the study '
                    f'({type(exc).__name__}: {exc})') from None
    params = params_record(paths)
    mine = study_record(study, config_dir, params)
    changed = [k for k in mine if mine[k] != recorded.get(k)]
    if changed:
        raise _Fail(f'--resume {folder}: the study differs from the one the folder was run with '
                    f"({', '.join(changed)}; file {recorded['file']})")
    try:
        rows = read_rows(os.path.join(folder, 'runs.csv'))
    except (OSError, ValueError, KeyError, StopIteration) as exc:
        raise _Fail(f"--resume {folder}: cannot read its runs.csv ({exc})") from None
    return study, config_dir, params, rows, partial


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        allow_abbrev=False, prog='monte_carlo',
        description='Run a robustness study (config/studies/*.yaml) on dask.distributed. '
        'Ctrl-C or SIGTERM writes the finished runs (summary.json marked partial) and exits 130 '
        '(143); --resume DIR runs the rest.')
    parser.add_argument('--study', help='the study file')
    parser.add_argument('--out', help='output directory (new or empty)')
    parser.add_argument('--resume', metavar='DIR', default=None,
                        help='finish the interrupted study in DIR: run only its missing runs and '
                        'write the complete files there (with --scheduler/--workers only)')
    parser.add_argument('--samples', type=int, default=None,
                        help="samples per scheme and trajectory (overrides the study's)")
    parser.add_argument('--trajectory', action='append', default=None, metavar='NAME',
                        help="run only this trajectory of the study's (repeatable)")
    parser.add_argument('--scheduler', default=None, metavar='ADDRESS',
                        help='an existing Dask scheduler (tcp://HOST:PORT); default: a LocalCluster')
    parser.add_argument('--workers', type=int, default=None,
                        help='LocalCluster worker processes (default: the number of cores)')
    parser.add_argument('--config', default=None, help='config directory (default: $WMR_ROOT/config)')
    parser.add_argument('--params-file', action='append', default=[], metavar='FILE',
                        help='a parameter file read after the config files, as the nodes read it '
                        '(repeatable; later files win): a variant, a tuned best.yaml')
    args = parser.parse_args(argv)

    def fail(message: str) -> int:
        print(f'monte_carlo: error: {message}', file=sys.stderr)
        return 2

    if args.workers is not None and args.workers < 1:
        return fail(f'--workers must be >= 1 (got {args.workers})')
    rows: list[dict] = []
    try:
        if args.resume:
            given = [f'--{k}' for k in ('study', 'out', 'samples', 'trajectory', 'config')
                     if getattr(args, k) is not None] + (['--params-file'] if args.params_file
                                                          else [])
            if given:
                return fail(f'--resume takes the study from DIR/summary.json: not with '
                            f'{", ".join(given)}')
            out = args.resume
            study, config_dir, params, rows, partial = _load_resume(out)
            check_output_dir(out, empty=False, what='--resume')
        else:
            if not args.study or not args.out:
                return fail('--study and --out are required (or --resume DIR)')
            out, config_dir = args.out, args.config or default_config_dir()
            params = params_record(args.params_file)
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
                          tuple(t for t in study.trajectories
                                if t in (args.trajectory or study.trajectories)),
                          args.samples or study.samples, study.seed, study.batch_size,
                          study.limit_tolerance, study.distributions)
        files = [entry['path'] for entry in params]
        scenarios = {(trajectory, scheme): load_scenario(trajectory, scheme, config_dir, files)
                     for trajectory in study.trajectories for scheme in study.schemes}
        if not args.resume:
            try:
                check_output_dir(out, empty=True)
            except OutputDirError as exc:
                hint = ''
                if os.path.isfile(os.path.join(out, 'summary.json')):
                    hint = ' (an interrupted study there goes on with --resume DIR)'
                return fail(f'{exc}{hint}')
    except (ConfigError, OutputDirError) as exc:
        return fail(str(exc))
    except _Fail as exc:
        return fail(str(exc))
    for cfg in scenarios.values():
        reason = unsupported(cfg)
        if reason:
            print(f'[monte_carlo] {reason}: its runs go through the scalar offline runner, about '
                  'a hundred times slower', file=sys.stderr)

    total = study.samples * len(study.schemes) * len(study.trajectories)
    tasks = plan(study, scenarios)
    if args.resume:
        have = {(r['trajectory'], r['scheme'], r['sample']) for r in rows}
        todo = [t for t in tasks if not all((t[0], t[1], i) in have for i in range(t[2], t[3]))]
        redo = {(t[0], t[1], i) for t in todo for i in range(t[2], t[3])}
        rows = [r for r in rows if (r['trajectory'], r['scheme'], r['sample']) not in redo]
        if not todo:
            write_outputs(out, rows, study, scenarios, config_dir, total, params)
            print(f'[monte_carlo] {out}: all {total} runs were there; files rewritten',
                  file=sys.stderr)
            return 0
        tasks = todo

    signals = Signals()
    wall = 0.0
    try:
        with Cluster(args.scheduler, args.workers) as cluster:
            client = cluster.client
            try:
                workers = len(client.scheduler_info()['workers'])
                again = f', {total - len(rows)} of them left' if args.resume else ''
                print(f'[monte_carlo] {total} runs ({study.samples} samples x '
                      f'{len(study.schemes)} schemes x {len(study.trajectories)} trajectories'
                      f'{again}) in batches of {study.batch_size} on {workers} worker(s) at '
                      f'{client.scheduler.address}', file=sys.stderr)
                started = time.perf_counter()
                run_tasks(tasks, scenarios, study, client, rows, signals, workers, len(rows))
                wall = time.perf_counter() - started
            except BatchError as exc:
                print(f'monte_carlo: error: {exc}', file=sys.stderr)
                return 1
            except Interrupted as stop:
                cluster.interrupt()
                summary = write_outputs(out, rows, study, scenarios, config_dir, total, params)
                print(f"[monte_carlo] interrupted ({stop}): {summary['runs_done']} of {total} "
                      f"runs kept in {out} (runs.csv; summary.json marked partial); "
                      f"scripts/monte_carlo.sh --resume {out} runs the other "
                      f"{total - summary['runs_done']}", file=sys.stderr, flush=True)
                return 128 + stop.signum
    except SchedulerUnreachable as exc:
        return fail(str(exc))
    finally:
        signals.restore()
    summary = write_outputs(out, rows, study, scenarios, config_dir, total, params)
    print(table(summary))
    print(f'\n{total} runs in {wall:.1f} s wall; files in {out}')
    return 0


if __name__ == '__main__':
    # Run from the importable module, not from __main__: the tasks then reach the workers as
    # references to wmr_robustness.monte_carlo (not pickled by value), so a worker process keeps
    # its state between tasks (_WARM).
    from wmr_robustness.monte_carlo import main as module_main
    sys.exit(module_main())
