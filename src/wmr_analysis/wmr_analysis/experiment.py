"""The experiment: every scheme of ``config/experiment.yaml`` (the paper's Scheme 1 and Scheme 2,
Scheme 3 and the Nav2 peer) on the sparse and dense staircases (Fig. 5), with the same limits and
friction, and a report beside the paper's figures. ``--scheme NAME`` (repeatable) runs other
schemes instead (``wmr_supervisor.schemes``).

``python -m wmr_analysis.experiment graph --out DIR`` (the main job, ``scripts/experiment.sh``) runs
each scenario as a node graph of its own through the bring-up (``scripts/run_scenario.sh``, by
default the control loop composed in one process; ``--layout processes``: every node its own
process), recorded to a bag, analyses the bags, and checks them against the offline runner.

``python -m wmr_analysis.experiment offline --out DIR`` composes the cores without ROS (the offline
runner); it also runs the variants that explain the differences from the paper (the turn on the
spot not held to 3 rad/s^2; the controllers without disturbance compensation) and the convergence
check (half the control period).
"""
from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import signal
import sys
import time

from wmr_common.conventions import format_duration
from wmr_common.entry import child_environment, end_with_starter
from wmr_common.outdir import OutputDirError, check_output_dir
from wmr_common.params import ConfigError, default_config_dir, file_error
from wmr_scenario.scenario import load_scenario

from .metrics import METRIC_KEYS, incompletion_reason
from .offline import run_metrics
from .report import comparison_table, print_table, write_report

TRAJECTORIES = ('sparse', 'dense')
SCHEMES = ('1', '2')  # the paper's Scheme 1 and Scheme 2 (config/experiment.yaml lists the default)
VARIANTS = {
    'unlimited_turn': 'turn on the spot not held to 3 rad/s^2 (Controller 2 only)',
    'paper_controllers': 'controllers as printed: no disturbance compensation',
}


def experiment_runs(schemes=SCHEMES, trajectories=TRAJECTORIES) -> list[tuple[str, str]]:
    """The (trajectory, scheme) pairs of the experiment: every scheme on each staircase."""
    return [(trajectory, scheme) for trajectory in trajectories for scheme in schemes]


def schemes_title(schemes) -> str:
    """'Scheme 1 and Scheme 2' for ('1', '2')."""
    names = [f'Scheme {s}' for s in schemes]
    return ' and '.join([', '.join(names[:-1]), names[-1]] if len(names) > 1 else names)


def _offline_run(job):
    """One offline run (in a worker): its index, metrics, data, why it did not complete, wall
    time."""
    index, config_dir, extra, trajectory, scheme = job
    started = time.perf_counter()
    cfg = load_scenario(trajectory, scheme, config_dir, extra)
    m, run = run_metrics(cfg)
    why = incompletion_reason(run.data, cfg.scenario)
    return index, (m, run.data, why, time.perf_counter() - started)


def _worker_start(parent: int):
    """A worker's signals. A Ctrl-C is the experiment's to handle, not each worker's: SIGINT is
    ignored (the pool forks its workers with SIGINT blocked, so none gets one before this). The
    experiment stops its workers with SIGTERM, which ends them at once (not the experiment's own
    handler). And a worker ends with the experiment whatever the pool's shutdown does
    (``end_with_starter``): once, in CI, two workers outlived an experiment stopped by Ctrl-C."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    end_with_starter(parent)


def offline_runs(config_dir: str, extra=(), runs=None, progress=None, variant: str | None = None,
                 workers: int | None = None):
    """Each of ``runs`` offline with the parameter files ``extra`` after the configuration, on
    ``workers`` processes (default: one per core; each run is independent and deterministic, so
    the figures do not depend on it); a ``variant``'s figures carry its name (``variant``) and, for
    a run that does not complete, why (``note``)."""
    runs = experiment_runs() if runs is None else runs
    progress = progress or (lambda line: print(line, flush=True))  # seen at once through a pipe
    jobs = [(i, config_dir, tuple(extra), trajectory, scheme)
            for i, (trajectory, scheme) in enumerate(runs)]
    workers = min(len(jobs), os.cpu_count() or 1) if workers is None else workers
    label = f'variant {variant}: ' if variant else ''
    progress(f'[offline] {label}{len(runs)} run(s) on {workers} process(es); each prints a line '
             'when it finishes')
    started = time.perf_counter()
    results = {}

    def collect(finished):
        for index, (m, run_data, why, wall) in finished:  # in the order the runs finish
            trajectory, scheme = runs[index]
            if variant:
                m['variant'] = variant
            if why:
                m['note'] = f'not complete: {why}'
            verdict = (f'complete at t={m["completion_time_s"]:.2f} s (at rest; reached the goal '
                       f'at t={m["goal_reached_time_s"]:.2f} s)' if m['completed']
                       else f'NOT complete: {why}')
            results[index] = (m, run_data)
            progress(f'[offline] {label}{len(results)}/{len(runs)} {trajectory:6s} scheme '
                     f'{scheme}: {verdict} ({run_data.t[-1]:.2f} s simulated, {wall:.1f} s wall, '
                     f'{time.perf_counter() - started:.0f} s since the start)')

    if workers > 1:
        # The workers and the pool's threads are born with SIGINT blocked; a Ctrl-C meanwhile
        # arrives once the pool stands, inside the block that stops it.
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            with multiprocessing.get_context('fork').Pool(workers, _worker_start,
                                                          (os.getpid(),)) as pool:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
                collect(pool.imap_unordered(_offline_run, jobs))  # leaving the block stops them
        finally:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    else:
        collect(map(_offline_run, jobs))
    metrics = [results[i][0] for i in range(len(runs))]
    data = [results[i][1] for i in range(len(runs))]
    return metrics, data


def convergence(base: list[dict], half: list[dict]) -> tuple[str, float]:
    """Table of the relative change of every figure when the control period is halved."""
    keys = [k for k in METRIC_KEYS if k not in ('switch_count', 'mlf_condition_held')]
    lines = ['| trajectory | scheme | ' + ' | '.join(keys) + ' |', '|' + '---|' * (len(keys) + 2)]
    worst = 0.0
    for a, b in zip(base, half):
        cells = []
        for k in keys:
            x, y = a[k], b[k]
            if x is None or y is None:
                cells.append('n/a')
                continue
            change = abs(y - x) / abs(x) if x else abs(y - x)
            worst = max(worst, change)
            cells.append(f'{100 * change:.2f} %')
        lines.append(f"| {a['trajectory']} | {a['scheme']} | " + ' | '.join(cells) + ' |')
    return '\n'.join(lines), worst


def run_offline(out: str, config_dir: str, with_variants: bool = True, schemes=SCHEMES,
                extra=(), trajectories=TRAJECTORIES) -> int:
    """The offline experiment into ``out``; ``extra``: parameter files after the configuration
    (each variant's own file comes after them, so the variant's change holds)."""
    os.makedirs(out, exist_ok=True)
    runs = experiment_runs(schemes, trajectories)
    extra = list(extra)
    started = time.perf_counter()
    metrics, data = offline_runs(config_dir, extra, runs=runs)
    elapsed = time.perf_counter() - started
    notes = [f'Offline runner, {elapsed:.1f} s wall for the {len(runs)} runs.']
    summary = {'main': metrics, 'wall_time_s': elapsed}
    if with_variants:
        for name, text in VARIANTS.items():
            variant = os.path.join(config_dir, 'variants', f'{name}.yaml')
            vm, _ = offline_runs(config_dir, extra + [variant], runs, variant=name)
            summary[name] = vm
            notes += ['', f'## Variant: {text} (`config/variants/{name}.yaml`)', '',
                      comparison_table(vm)]
        half_file = os.path.join(config_dir, 'variants', 'half_period.yaml')
        hm, _ = offline_runs(config_dir, extra + [half_file], runs, variant='half_period')
        table, worst = convergence(metrics, hm)
        summary['half_period'] = hm
        summary['convergence_worst_relative_change'] = worst
        notes += ['', '## Convergence: half the control period and physics substep '
                  '(`config/variants/half_period.yaml`)',
                  '', 'Relative change of each figure:', '', table, '',
                  f'Largest change: {100 * worst:.2f} %.']
    report = write_report(out, metrics, data, f'Offline experiment: {schemes_title(schemes)} on the '
                          'staircases of Fig. 5', '\n'.join(notes))
    with open(os.path.join(out, 'summary.json'), 'w', encoding='utf-8') as f:
        json.dump(summary, f, indent=2)
    print()
    print(print_table(metrics))
    print(f'\nreport: {report}')
    return 0


class Interrupted(Exception):
    """SIGINT or SIGTERM reached the experiment (``signum``)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _Scenario:
    """``scripts/run_scenario.sh`` as a child process that a signal to the experiment stops in
    order: SIGINT and SIGTERM are passed on to it (a terminal's Ctrl-C reaches it too, in the same
    process group; it ignores a second one), and the experiment waits for it to stop its nodes and
    close its bag, never killing it, then raises :class:`Interrupted`."""

    def __init__(self):
        self.child = None
        self.signum = None
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum, _frame):
        first = self.signum is None
        self.signum = self.signum or signum
        if self.child is not None and self.child.poll() is None:
            if first:
                self.child.send_signal(signal.SIGINT)
        else:
            raise Interrupted(signum)  # between runs, or in the offline comparison

    def run(self, args, timeout: float) -> int:
        import subprocess
        if self.signum is not None:
            raise Interrupted(self.signum)
        self.child = subprocess.Popen(args, env=child_environment())
        try:
            status = self.child.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.child.send_signal(signal.SIGINT)
            status = self.child.wait()
        finally:
            self.child = None
        if self.signum is not None:
            raise Interrupted(self.signum)
        return status




def graph_time_left(remaining: list[tuple[str, float]], done: list[tuple[str, float, float]],
                    wall_so_far: float) -> float:
    """Wall seconds the runs ``remaining`` ((trajectory, reference duration)) should take, from
    the runs ``done`` ((trajectory, reference duration, simulated time to completion)), which took
    ``wall_so_far`` together, their analysis included. A run simulates more than its reference's
    duration (the time held in turns, the settling): each remaining run is stretched as the done
    runs of its trajectory were on average, or as all done runs were, and costs the done runs'
    wall time per simulated second."""
    simulated = sum(sim for _, _, sim in done)
    overall = simulated / sum(duration for _, duration, _ in done)
    stretch = {}
    for trajectory in {t for t, _, _ in done}:
        ratios = [sim / duration for t, duration, sim in done if t == trajectory]
        stretch[trajectory] = sum(ratios) / len(ratios)
    return sum(duration * stretch.get(t, overall) for t, duration in remaining) * (
        wall_so_far / simulated)


def run_graph(out: str, config_dir: str, root: str, timeout: float, schemes=SCHEMES,
              extra=(), trajectories=TRAJECTORIES, layout: str = 'composed') -> int:
    """Every run as a node graph in ``layout`` (scripts/run_scenario.sh), then the report from the
    bags. SIGINT
    or SIGTERM stops the current run's graph (its bag is closed), writes the report of the runs that
    completed and returns 130 (143 for SIGTERM)."""
    from .analyze import analyze_bag, check_mlf, mlf_tolerances
    os.makedirs(out, exist_ok=True)
    print(f'[experiment] report folder: {out}', flush=True)
    metrics, data, failures, walls = [], [], [], {}
    runs = experiment_runs(schemes, trajectories)
    extra = [os.path.abspath(path) for path in extra]
    # The reference's duration of each run, for the time left (graph_time_left).
    expected = [load_scenario(t, s, config_dir, extra).trajectory.duration for t, s in runs]
    done: list[tuple[str, float, float]] = []  # (trajectory, reference duration, simulated time)
    scenario = _Scenario()
    wall_so_far = 0.0
    current = None
    try:
        for i, (trajectory, scheme) in enumerate(runs, 1):
            run_dir = os.path.join(out, f'{trajectory}-scheme{scheme}')
            left = ''
            if done:
                seconds = graph_time_left(
                    [(t, d) for (t, _), d in zip(runs[i - 1:], expected[i - 1:])], done,
                    wall_so_far)
                left = (f'; about {format_duration(seconds)} left for the graph runs, then the '
                        'offline comparison and the report')
            print(f'[experiment] run {i}/{len(runs)}: {trajectory}, scheme {scheme} -> {run_dir}'
                  f'{left}', flush=True)
            current = (i, trajectory, scheme, run_dir)
            started = time.perf_counter()
            status = scenario.run(['bash', os.path.join(root, 'scripts', 'run_scenario.sh'),
                                   '--trajectory', trajectory, '--scheme', scheme,
                                   '--out', run_dir, '--layout', layout]
                                  + [a for path in extra for a in ('--params-file', path)], timeout)
            walls[f'{trajectory}-{scheme}'] = time.perf_counter() - started
            if status != 0:
                failures.append(f'{trajectory} scheme {scheme}: run_scenario.sh exited {status}'
                                f'{_why(run_dir)}')
                continue
            run, m = analyze_bag(os.path.join(run_dir, 'bag'), config_dir, trajectory, scheme)
            m['mlf_verified'], _ = check_mlf(run.transitions, *mlf_tolerances(config_dir, scheme))
            metrics.append(m)
            data.append(run)
            done.append((trajectory, expected[i - 1], float(run.t[-1])))
            wall_so_far += time.perf_counter() - started
        current = None
        print('[experiment] offline runner on the same scenarios, for comparison', flush=True)
        return _graph_report(out, config_dir, runs, metrics, data, failures, walls, extra, layout)
    except Interrupted as stop:
        status = 130  # interrupted, by SIGINT or SIGTERM
        notes = [f'Interrupted by {stop} ', '']
        if current is not None:
            i, trajectory, scheme, run_dir = current
            notes[0] += (f'during run {i}/{len(runs)} ({trajectory}, scheme {scheme}); its graph '
                         f'was stopped and its bag closed in {run_dir}.')
        report = write_report(out, metrics, data, 'The paper\'s experiment on the node graph '
                              '(interrupted)', '\n'.join(notes)) if metrics else None
        kept = (f'the report of the {len(metrics)} completed run(s) is {report}' if report
                else 'no run had completed')
        where = f'; the interrupted run\'s bag is in {current[3]}' if current else ''
        print(f'[experiment] interrupted ({stop}): {kept}{where}', file=sys.stderr, flush=True)
        return status


def _why(run_dir: str) -> str:
    """': <the verdict's reason>' from the run's run.json, if it says one."""
    try:
        with open(os.path.join(run_dir, 'run.json'), encoding='utf-8') as f:
            reason = json.load(f)['verdict']['reason']
    except (OSError, KeyError, TypeError, ValueError):
        return ''
    return f': {reason}' if reason else ''


def _graph_report(out, config_dir, runs, metrics, data, failures, walls, extra,
                  layout='composed') -> int:
    """The offline comparison and the report of the graph's runs."""
    offline, _ = offline_runs(config_dir, extra, runs=runs)
    how = ('the control loop composed in one process, the recorder and the monitor in their own'
           if layout == 'composed' else 'every node its own process')
    notes = [f'Each run: a node graph of its own (scripts/run_scenario.sh --layout {layout}: {how}), '
             'lockstep, recorded to `<run>/bag`; figures computed from the bags.', '',
             'Wall time per run: ' + ', '.join(f'{k} {v:.0f} s' for k, v in walls.items()) + '.', '',
             '## The same scenarios offline (no ROS)', '', comparison_table(offline)]
    agreement = []
    for m in metrics:
        o = next(x for x in offline if (x['trajectory'], x['scheme']) == (m['trajectory'], m['scheme']))
        diffs = {k: abs((m[k] or 0) - (o[k] or 0)) for k in METRIC_KEYS
                 if isinstance(o[k], (int, float)) and not isinstance(o[k], bool)}
        agreement.append(f"{m['trajectory']} scheme {m['scheme']}: largest difference graph - offline "
                         f'{max(diffs.values()):.3g}')
    notes += ['', '## Graph against offline', ''] + [f'- {a}' for a in agreement]
    if failures:
        notes += ['', '## Failed runs', ''] + [f'- {f}' for f in failures]
    report = write_report(out, metrics, data, 'The paper\'s experiment on the node graph',
                          '\n'.join(notes))
    print()
    if metrics:
        print(print_table(metrics))
    for a in agreement:
        print(f'[experiment] {a}')
    for f in failures:
        print(f'[experiment] FAILED: {f}', file=sys.stderr)
    print(f'\nreport: {report}')
    return 1 if failures else 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        allow_abbrev=False, prog='experiment', description=__doc__.split('\n\n')[0])
    sub = parser.add_subparsers(dest='mode', required=True)
    off = sub.add_parser('offline', allow_abbrev=False, help='compose the cores without ROS')
    off.add_argument('--out', required=True, help='report directory')
    off.add_argument('--config', default=None, help='config directory (default $WMR_ROOT/config)')
    off.add_argument('--no-variants', action='store_true', help='only the main runs')
    off.add_argument('--check', action='store_true',
                     help='check the arguments, the parameter files and --out, run nothing')
    off.add_argument('--allow-nonempty-out', action='store_true',
                     help='take a --out that already holds files (offline_experiment.sh, whose '
                     'Pareto sweep writes there beside it after --check found it empty)')
    graph = sub.add_parser('graph', allow_abbrev=False,
                           help='each run as a node graph of its own, recorded')
    graph.add_argument('--out', required=True, help='report directory')
    graph.add_argument('--config', default=None, help='config directory (default $WMR_ROOT/config)')
    graph.add_argument('--timeout', type=float, default=3600.0, help='wall seconds per run')
    graph.add_argument('--layout', choices=('composed', 'processes'), default='composed',
                       help='composed (default): the control loop in one process; processes: '
                       'every node its own process')
    for command in (off, graph):
        command.add_argument('--scheme', action='append', metavar='NAME', dest='schemes',
                             help='a scheme to run on both staircases (config/supervisor_NAME.yaml; '
                             'repeatable; default: experiment.schemes of config/experiment.yaml)')
        command.add_argument('--trajectory', action='append', metavar='NAME', dest='trajectories',
                             help='a trajectory to run every scheme on (config/trajectory.yaml; '
                             'repeatable; default: sparse and dense)')
        command.add_argument('--params-file', action='append', default=[], metavar='FILE',
                             dest='extra', help='a further ROS 2 parameter file for every node, '
                             'as run_scenario.sh takes it (repeatable)')
    args = parser.parse_args(argv)
    config_dir = args.config or default_config_dir()
    trajectories = tuple(dict.fromkeys(args.trajectories)) if args.trajectories else TRAJECTORIES
    try:
        if args.schemes:
            schemes = tuple(dict.fromkeys(args.schemes))
        else:  # the schemes of config/experiment.yaml that have their automaton file
            from .pareto import experiment_schemes
            present, skipped = experiment_schemes(config_dir)
            for scheme in skipped:
                print(f'[experiment] skipping scheme {scheme}: no config/supervisor_{scheme}.yaml',
                      file=sys.stderr)
            schemes = tuple(present)
        for path in args.extra:
            if not os.path.isfile(path):
                raise file_error(path, 'no such file')
        for trajectory, scheme in experiment_runs(schemes, trajectories):
            # an unknown scheme or trajectory, or a bad parameter file, is refused before any run
            load_scenario(trajectory, scheme, config_dir, args.extra)
        # last, so that a refusal above leaves no folder: a folder that cannot be written, or that
        # holds files (an earlier report, run folders) which the job would replace or trip over
        check_output_dir(args.out, empty=not getattr(args, 'allow_nonempty_out', False),
                         what='report folder')
        if getattr(args, 'check', False):
            return 0
        if args.mode == 'graph':
            root = os.environ.get('WMR_ROOT') or os.path.dirname(os.path.abspath(config_dir))
            return run_graph(os.path.abspath(args.out), config_dir, root, args.timeout, schemes,
                             args.extra, trajectories, args.layout)
        return run_offline(args.out, config_dir, not args.no_variants, schemes, args.extra,
                           trajectories)
    except (ConfigError, OutputDirError) as exc:
        print(f'experiment: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # the offline experiment (the graph's handles its signals itself)
        print('experiment: interrupted (SIGINT): nothing written for the runs in progress',
              file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
