"""Parameters chosen by the robustness study: a multi-objective search (optuna) whose trials are
scored on perturbed plants of a study and evaluated on dask.distributed.

``scripts/tune.sh --study F --scheme NAME --space SPACE.yaml --trials N --samples M --out DIR
[--trajectory NAME] [--scheduler ADDRESS] [--workers N] [--config DIR]``;
``scripts/tune.sh --resume DIR [--trials N] [--scheduler ADDRESS] [--workers N]``

**The space** (``SPACE.yaml``, an example in ``config/studies/tune_scheme3.yaml``) maps each
searched parameter to its range::

    parameters:
      heading_controller.kp[1]: [10.0, 50.0]        # NODE.PARAMETER[i]: one element of an array
      position_controller.disturbance_gain: {range: [0.05, 1.0], log: true}
      supervisor.corner_rate: [0.5, 1.0]            # the rate of the scheme's corner_rate resets

NODE is a controller the scheme names or ``supervisor``; PARAMETER a double (or a double array,
with its index) of that node's own schema -- not a shared one (robot, limits, period): those are
the plant's too. ``supervisor.corner_rate`` is the rate r of every ``corner_rate r`` reset of the
scheme's automaton. Both ends of a range must be values the node accepts (each is checked by
loading the scenario with it); an unknown node or parameter, an empty or reversed range, or an
end the node refuses is one line and exit status 2.

**A trial** is one set of values. It runs the scheme on the nominal plant and on the study's
samples 0 .. M-1 (the same plants for every trial) of each trajectory (``--trajectory``, default
the study's), in the batch runner (the scalar runner for a kind without a compiled
implementation), and is scored by

* two objectives, minimised: the p95 of the completion time (a run that does not complete counts
  with its simulated time, when it failed) and the p95 of the worst corner overshoot, each summed
  over the trajectories;
* one constraint: the p99 of each run's largest limit ratio (speed, lateral and angular
  acceleration, the figure over the limit) at most 1 + the study's ``limit_tolerance``; optuna
  ranks infeasible trials by how far they are over.

The first trial is the defaults (the values of the config files, ``--params-file`` included).
The sampler is optuna's TPE (multi-objective, with the constraint; seeded by the study's seed;
random for the first quarter of the trials, at least four), asked for one trial per worker at a
time; each trial is one Dask task.

**Writes** into DIR: ``trials.csv`` (one row per finished trial: its values, objectives,
constraint, nominal figures, and whether it is feasible, on the robust Pareto front, the
defaults, the best), ``best.yaml`` (a parameter file of the best trial that ``--params-file``
takes in every command), ``front.png`` (the robust Pareto front beside the nominal one, the
defaults marked), ``tune.json`` (the search, for ``--resume``) and ``optuna.journal`` (optuna's
storage).

**The best trial**: of the eligible trials -- the feasible ones when the defaults are feasible;
when they are not (the study's noise breaks the angular-acceleration limit in nearly every run),
those whose p99 limit ratio is at most 1 % (``LIMIT_SLACK``) above the defaults' -- the robust
Pareto front; of the front, those no worse than the defaults on both objectives; of those, the one
with the smallest sum of its objectives relative to the defaults'. The defaults themselves when no
trial is so (best.yaml then holds the defaults, and the last line says so).

Ctrl-C (SIGINT) or SIGTERM keeps the finished trials (the files are written from them), says so
in one line and exits 130 (143); ``--resume DIR`` continues the search until ``--trials`` (the
recorded number unless given) trials have finished.
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import re
import sys
import tempfile
import time
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import yaml

from wmr_scenario.perturbation import Perturbation
from wmr_scenario.scenario import load_scenario
from wmr_common.outdir import OutputDirError, check_output_dir
from wmr_common.params import (DOUBLE, DOUBLE_ARRAY, ConfigError, YamlFileError, default_config_dir,
                               load_parameter_files, load_yaml_file, nested)

from .batch import BatchRunner, unsupported
from .monte_carlo import (LIMIT_FIGURES, Cluster, Interrupted, SchedulerUnreachable, Signals, scalar_figures,
                          wait_some)
from .study import Study, StudyError, load_study

PROG = 'tune'
TUNE_JSON = 'tune.json'
JOURNAL = 'optuna.journal'
CORNER_RATE = 'supervisor.corner_rate'
LIMIT_SLACK = 0.01  # defaults over the limits: a best trial within 1 % of their p99 limit ratio
_NAME = re.compile(r'^([A-Za-z_][A-Za-z0-9_]*)\.([A-Za-z_][A-Za-z0-9_.]*?)(?:\[(\d+)\])?$')
_RATE_RESET = re.compile(r'^corner_rate\s+\S+$')


class TuneError(Exception):
    """Bad input: one line, exit status 2."""


# --- the space -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Dimension:
    """One searched parameter: ``node``, ``parameter``, ``index`` (an array's element, or None),
    its range and whether it is searched on a log scale."""

    key: str
    node: str
    parameter: str
    index: int | None
    low: float
    high: float
    log: bool = False


def _range(key: str, spec) -> tuple[float, float, bool]:
    log = False
    if isinstance(spec, dict):
        unknown = set(spec) - {'range', 'log'}
        if unknown or 'range' not in spec:
            raise TuneError(f"space: {key}: give [low, high] or {{range: [low, high], log: "
                            f"true|false}} (got keys {', '.join(sorted(spec))})")
        log = spec.get('log', False)
        if not isinstance(log, bool):
            raise TuneError(f'space: {key}: log must be true or false (got {log!r})')
        spec = spec['range']
    if (not isinstance(spec, list) or len(spec) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in spec)):
        raise TuneError(f'space: {key}: the range must be two numbers [low, high] (got {spec!r})')
    low, high = float(spec[0]), float(spec[1])
    if not (math.isfinite(low) and math.isfinite(high)):
        raise TuneError(f'space: {key}: the range must be finite (got [{low:g}, {high:g}])')
    if not low < high:
        raise TuneError(f'space: {key}: the range [{low:g}, {high:g}] is empty: low must be below '
                        'high')
    if log and low <= 0.0:
        raise TuneError(f'space: {key}: a log range must be above 0 (got [{low:g}, {high:g}])')
    return low, high, log


def load_space(path: str) -> list[Dimension]:
    """The dimensions of the space file ``path`` (names only; :func:`check_space` checks them
    against a scheme). Raises TuneError with one line."""
    try:
        document = load_yaml_file(path)
    except YamlFileError as exc:
        raise TuneError(f'space {path}: {exc}') from None
    if not isinstance(document, dict) or set(document) != {'parameters'} \
            or not isinstance(document['parameters'], dict) or not document['parameters']:
        raise TuneError(f'space {path}: expected one key, parameters, mapping NODE.PARAMETER to '
                        'its range')
    dims = []
    for key, spec in document['parameters'].items():
        match = _NAME.match(str(key))
        if match is None:
            raise TuneError(f'space: {key}: not NODE.PARAMETER or NODE.PARAMETER[i]')
        low, high, log = _range(str(key), spec)
        node, parameter, index = match.group(1), match.group(2), match.group(3)
        dims.append(Dimension(str(key), node, parameter, None if index is None else int(index),
                              low, high, log))
    return dims


def _corner_edges(cfg) -> dict[str, list[str]]:
    """The edges of ``cfg``'s automaton with a ``corner_rate`` reset: name -> its resets."""
    return {e.name: list(e.reset) for e in cfg.automaton.edges
            if any(_RATE_RESET.match(r) for r in e.reset)}


def check_space(dims: Sequence[Dimension], cfg) -> dict[str, float]:
    """Check every dimension against the scenario ``cfg`` (module docstring); the defaults (the
    config files' values) by key. Raises TuneError with one line."""
    from wmr_controllers.registry import controller_schema, controller_values
    from wmr_common.protocol import parse_rate_reset
    defaults = {}
    for dim in dims:
        if dim.key == CORNER_RATE:
            edges = _corner_edges(cfg)
            if not edges:
                raise TuneError(f'space: {dim.key}: scheme {cfg.scheme} has no corner_rate reset')
            rates = [rate for resets in edges.values() for r in resets if _RATE_RESET.match(r)
                     for rate in [parse_rate_reset(r)[1]] if rate is not None]
            defaults[dim.key] = float(min(rates))
            continue
        if dim.node not in cfg.controllers:
            known = ', '.join(sorted(cfg.controllers)) + ', supervisor (corner_rate)'
            raise TuneError(f'space: {dim.key}: {dim.node} is not a node the scheme tunes (its '
                            f'nodes: {known})')
        values = controller_values(load_parameter_files(cfg.files[dim.node], dim.node), dim.node)
        own = {p.name: p for p in controller_schema(values['kind'])}
        param = own.get(dim.parameter)
        if param is None or param.type not in (DOUBLE, DOUBLE_ARRAY):
            doubles = ', '.join(n for n, p in own.items() if p.type in (DOUBLE, DOUBLE_ARRAY))
            what = 'not a parameter of' if param is None else 'not a number of'
            raise TuneError(f"space: {dim.key}: {dim.parameter} is {what} {dim.node}'s kind "
                            f"'{values['kind']}' (its numbers: {doubles})")
        value = values[dim.parameter]
        if param.type == DOUBLE_ARRAY:
            if dim.index is None or not 0 <= dim.index < len(value):
                raise TuneError(f'space: {dim.key}: {dim.parameter} is an array of {len(value)}: '
                                f'name one element, {dim.parameter}[0] .. [{len(value) - 1}]')
            value = value[dim.index]
        elif dim.index is not None:
            raise TuneError(f'space: {dim.key}: {dim.parameter} is a number, not an array')
        defaults[dim.key] = float(value)
    return defaults


def sections(dims: Sequence[Dimension], values: dict[str, float], cfg) -> dict[str, dict]:
    """The parameter-file sections ({node: {dotted name: value}}) that set ``values``."""
    from wmr_controllers.registry import controller_values
    out: dict[str, dict[str, Any]] = {}
    for dim in dims:
        value = float(values[dim.key])
        if dim.key == CORNER_RATE:
            sup = out.setdefault('supervisor', {})
            for edge, resets in _corner_edges(cfg).items():
                sup[f'automaton.edge.{edge}.reset'] = [
                    f'corner_rate {value!r}' if _RATE_RESET.match(r) else r for r in resets]
            continue
        node = out.setdefault(dim.node, {})
        if dim.index is None:
            node[dim.parameter] = value
        else:
            if dim.parameter not in node:
                current = controller_values(load_parameter_files(cfg.files[dim.node], dim.node),
                                            dim.node)[dim.parameter]
                node[dim.parameter] = [float(v) for v in current]
            node[dim.parameter][dim.index] = value
    return out


def parameter_file_text(section_values: dict[str, dict], comment: str = '') -> str:
    """A ROS 2 parameter file of ``section_values`` (sections for ``/**/NODE``)."""
    document = {f'/**/{node}': {'ros__parameters': nested(values)}
                for node, values in section_values.items()}
    head = ''.join(f'# {line}\n' for line in comment.splitlines())
    return head + yaml.safe_dump(document, sort_keys=False, default_flow_style=None)


def check_ends(dims: Sequence[Dimension], defaults: dict[str, float], trajectory: str,
               scheme: str, config_dir: str, extra: Sequence[str]) -> None:
    """Load the scenario with each end of each range (the others at their defaults): an end that
    a node refuses is one line."""
    base = load_scenario(trajectory, scheme, config_dir, extra)
    with tempfile.TemporaryDirectory(prefix='wmr-tune-') as tmp:
        for dim in dims:
            for end in (dim.low, dim.high):
                values = dict(defaults, **{dim.key: end})
                path = os.path.join(tmp, 'check.yaml')
                with open(path, 'w', encoding='utf-8') as f:
                    f.write(parameter_file_text(sections(dims, values, base)))
                try:
                    load_scenario(trajectory, scheme, config_dir, [*extra, path])
                except ConfigError as exc:
                    raise TuneError(f'space: {dim.key}: {end:g} is refused ({exc})') from None


# --- a trial -------------------------------------------------------------------------------------
def _ratios(figures: dict, limits) -> float:
    return max(figures[key] / getattr(limits, attr) for key, attr in LIMIT_FIGURES.values())


def evaluate(text: str, scheme: str, trajectories: Sequence[str], config_dir: str,
             extra: Sequence[str], study: Study, samples: int) -> dict:
    """One trial (a Dask task): the scheme with the parameter file ``text`` on the nominal plant
    and on samples 0 .. ``samples``-1 of each trajectory. Its scores (module docstring)."""
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix='wmr-trial-') as tmp:
        path = os.path.join(tmp, 'trial.yaml')
        with open(path, 'w', encoding='utf-8') as f:
            f.write(text)
        scenarios = [load_scenario(t, scheme, config_dir, [*extra, path]) for t in trajectories]
    score = {'completion_p95_s': 0.0, 'overshoot_p95_m': 0.0, 'nominal_completion_s': 0.0,
             'nominal_overshoot_m': 0.0, 'completed': 0, 'runs': 0}
    ratios = []
    perturbations = [Perturbation()] + study.samples_of(0, samples)
    for cfg in scenarios:
        if unsupported(cfg) is None:
            figures = BatchRunner(cfg, perturbations).run().metrics
        else:
            figures = [scalar_figures(cfg, p) for p in perturbations]
        nominal, robust = figures[0], figures[1:]
        times = [f['completion_time_s'] if f['completed'] else f['simulated_time_s']
                 for f in robust]
        score['completion_p95_s'] += float(np.percentile(times, 95))
        score['overshoot_p95_m'] += float(np.percentile([f['max_corner_overshoot_m']
                                                         for f in robust], 95))
        score['nominal_completion_s'] += (nominal['completion_time_s'] if nominal['completed']
                                          else nominal['simulated_time_s'])
        score['nominal_overshoot_m'] += nominal['max_corner_overshoot_m']
        score['completed'] += sum(1 for f in robust if f['completed'])
        score['runs'] += len(robust)
        ratios += [_ratios(f, cfg.limits) for f in robust]
    score['limit_ratio_p99'] = float(np.percentile(ratios, 99))
    score['seconds'] = time.perf_counter() - started
    return score


# --- the search ----------------------------------------------------------------------------------
def _optuna():
    import optuna
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def open_search(out: str, seed: int, trials: int, create: bool):
    optuna = _optuna()
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend
    storage = JournalStorage(JournalFileBackend(os.path.join(out, JOURNAL)))
    # few random trials first: a small budget is mostly spent where the good ones were
    sampler = optuna.samplers.TPESampler(seed=seed, multivariate=True,
                                         n_startup_trials=max(4, trials // 4))
    if create:
        return optuna.create_study(study_name='tune', storage=storage, sampler=sampler,
                                   directions=['minimize', 'minimize'])
    return optuna.load_study(study_name='tune', storage=storage, sampler=sampler)


def _trial_values(trial, dims: Sequence[Dimension]) -> dict[str, float]:
    return {d.key: float(trial.suggest_float(d.key, d.low, d.high, log=d.log)) for d in dims}


@dataclass
class Search:
    """The recorded search (tune.json)."""

    study: str
    scheme: str
    space: str
    trials: int
    samples: int
    trajectories: list
    config: str
    extra: list

    def record(self) -> dict:
        return dict(self.__dict__)


class Progress:
    """One line per finished trial: trials done of the total, elapsed wall time, the time left
    (the remaining trials at the mean wall time of the finished ones, shared by the workers)."""

    def __init__(self, total: int, done: int, workers: int, stream=sys.stderr):
        self.total, self.done, self.workers, self.stream = total, done, max(1, workers), stream
        self.started = time.perf_counter()
        self.seconds: list[float] = []

    def update(self, seconds: float, line: str) -> None:
        self.done += 1
        self.seconds.append(seconds)
        elapsed = time.perf_counter() - self.started
        left = (self.total - self.done) * float(np.mean(self.seconds)) / self.workers
        width = 30
        filled = int(width * self.done / self.total) if self.total else width
        self.stream.write(f'[{PROG}] [{"#" * filled}{"." * (width - filled)}] '
                          f'{self.done}/{self.total} trials, {elapsed:.0f} s elapsed, '
                          f'{left:.0f} s left; {line}\n')
        self.stream.flush()


def run_trials(search: Search, dims, defaults, optuna_study, client, workers: int,
               signals: Signals, scenario_cfg, study: Study) -> None:
    """Ask, evaluate on the cluster and tell until ``search.trials`` trials have finished."""
    optuna = _optuna()
    trials = optuna_study.get_trials(deepcopy=False)
    for stale in (t for t in trials if t.state == optuna.trial.TrialState.RUNNING):
        optuna_study.tell(stale.number, state=optuna.trial.TrialState.FAIL)  # a killed search's
    finished = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not any(t.user_attrs.get('default') for t in finished):
        optuna_study.enqueue_trial(defaults)  # asked first
        default_next = True
    else:
        default_next = False
    progress = Progress(search.trials, len(finished), workers)
    pending: dict = {}
    asked = len(finished)
    try:
        while progress.done < search.trials:
            while len(pending) < workers and asked < search.trials:
                trial = optuna_study.ask()
                if default_next:
                    trial.set_user_attr('default', True)
                    default_next = False
                values = _trial_values(trial, dims)
                text = parameter_file_text(sections(dims, values, scenario_cfg))
                future = client.submit(evaluate, text, search.scheme, search.trajectories,
                                       search.config, search.extra, study, search.samples,
                                       key=f'wmr-trial-{trial.number}-{time.time_ns()}',
                                       pure=False, retries=2)
                pending[future] = trial
                asked += 1
            for future in wait_some(pending, signals):
                trial = pending.pop(future)
                score = future.result()
                constraint = score['limit_ratio_p99'] - (1.0 + study.limit_tolerance)
                trial.set_constraint('limits_p99', constraint)
                trial.set_user_attr('constraint', constraint)
                for key, value in score.items():
                    trial.set_user_attr(key, value)
                optuna_study.tell(trial, [score['completion_p95_s'], score['overshoot_p95_m']])
                progress.update(score['seconds'], f"trial {trial.number}: completion p95 "
                                f"{score['completion_p95_s']:.2f} s, overshoot p95 "
                                f"{100 * score['overshoot_p95_m']:.1f} cm, limits p99 "
                                f"{score['limit_ratio_p99']:.2f}x")
    except Interrupted:
        client.cancel(list(pending))
        for trial in pending.values():
            optuna_study.tell(trial, state=optuna.trial.TrialState.FAIL)
        raise


# --- the outputs ---------------------------------------------------------------------------------
def _dominates(a, b) -> bool:
    return all(x <= y for x, y in zip(a, b)) and any(x < y for x, y in zip(a, b))


def _front(points: dict) -> list:
    return [k for k, p in points.items() if not any(_dominates(q, p) for q in points.values())]


def choose(rows: list[dict]) -> dict:
    """The best row (module docstring): marks ``pareto`` and ``best`` in ``rows``."""
    default = next(r for r in rows if r['default'])
    if default['constraint'] <= 0.0:
        ok = [r for r in rows if r['constraint'] <= 0.0]
    else:  # no trial may be worse on the limits than the defaults, to LIMIT_SLACK
        ok = [r for r in rows if r['limit_ratio_p99'] <= default['limit_ratio_p99']
              * (1.0 + LIMIT_SLACK)]
    eligible = {r['trial']: (r['completion_p95_s'], r['overshoot_p95_m']) for r in ok}
    front = set(_front(eligible))
    dp = (default['completion_p95_s'], default['overshoot_p95_m'])
    best, best_sum = default, 2.0
    for r in rows:
        r['pareto'] = r['trial'] in front
        p = eligible.get(r['trial'])
        if p is None or r['trial'] not in front or r is default:
            continue
        if p[0] <= dp[0] and p[1] <= dp[1] and p != dp:
            total = p[0] / dp[0] + (p[1] / dp[1] if dp[1] > 0 else 1.0)
            if total < best_sum:
                best, best_sum = r, total
    for r in rows:
        r['best'] = r is best
    return best


def trial_rows(optuna_study, dims) -> list[dict]:
    optuna = _optuna()
    rows = []
    for t in optuna_study.get_trials(deepcopy=False):
        if t.state != optuna.trial.TrialState.COMPLETE:
            continue
        row = {'trial': t.number, 'default': bool(t.user_attrs.get('default'))}
        row.update({d.key: t.params[d.key] for d in dims})
        for key in ('completion_p95_s', 'overshoot_p95_m', 'limit_ratio_p99', 'constraint',
                    'nominal_completion_s', 'nominal_overshoot_m', 'completed', 'runs'):
            row[key] = t.user_attrs[key]
        row['feasible'] = row['constraint'] <= 0.0
        rows.append(row)
    return rows


def write_front(path: str, rows: list[dict]) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    for which, xkey, ykey, colour in (('robust (p95 over the samples)', 'completion_p95_s',
                                       'overshoot_p95_m', 'tab:blue'),
                                      ('nominal plant', 'nominal_completion_s',
                                       'nominal_overshoot_m', 'tab:orange')):
        points = {r['trial']: (r[xkey], r[ykey]) for r in rows}
        front = sorted(points[k] for k in _front(points))
        ax.scatter([p[0] for p in points.values()], [100 * p[1] for p in points.values()],
                   s=14, color=colour, alpha=0.45)
        ax.plot([p[0] for p in front], [100 * p[1] for p in front], '-o', color=colour, ms=4,
                label=f'front, {which}')
        default = next(r for r in rows if r['default'])
        ax.scatter([default[xkey]], [100 * default[ykey]], marker='*', s=180, color=colour,
                   edgecolor='black', zorder=5, label=f'defaults, {which}')
    best = next(r for r in rows if r['best'])
    ax.scatter([best['completion_p95_s']], [100 * best['overshoot_p95_m']], marker='D', s=60,
               facecolor='none', edgecolor='black', zorder=6, label='best (best.yaml)')
    ax.set_xlabel('completion time [s]')
    ax.set_ylabel('worst corner overshoot [cm]')
    ax.set_title('Trials: robust and nominal Pareto fronts')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_outputs(out: str, search: Search, dims, optuna_study, scenario_cfg) -> tuple[dict, list]:
    rows = trial_rows(optuna_study, dims)
    if not rows or not any(r['default'] for r in rows):
        return {}, rows
    best = choose(rows)
    columns = (['trial'] + [d.key for d in dims] + ['completion_p95_s', 'overshoot_p95_m',
               'limit_ratio_p99', 'constraint', 'feasible', 'nominal_completion_s',
               'nominal_overshoot_m', 'completed', 'runs', 'pareto', 'default', 'best'])
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator='\n')
    writer.writerow(columns)
    for r in rows:
        writer.writerow([('true' if r[c] else 'false') if isinstance(r[c], bool) else
                         repr(r[c]) if isinstance(r[c], float) else r[c] for c in columns])
    with open(os.path.join(out, 'trials.csv'), 'w', encoding='utf-8') as f:
        f.write(buffer.getvalue())
    values = {d.key: best[d.key] for d in dims}
    comment = (f'scripts/tune.sh: the best of {len(rows)} trials of scheme {search.scheme} '
               f'(trial {best["trial"]}{", the defaults" if best["default"] else ""}): '
               f'completion p95 {best["completion_p95_s"]:.3f} s, overshoot p95 '
               f'{100 * best["overshoot_p95_m"]:.2f} cm, limits p99 '
               f'{best["limit_ratio_p99"]:.3f}x, over samples 0-{search.samples - 1} of '
               f'{search.study} ({", ".join(search.trajectories)})')
    with open(os.path.join(out, 'best.yaml'), 'w', encoding='utf-8') as f:
        f.write(parameter_file_text(sections(dims, values, scenario_cfg), comment))
    write_front(os.path.join(out, 'front.png'), rows)
    return best, rows


# --- the command ---------------------------------------------------------------------------------
def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        allow_abbrev=False, prog=PROG,
        description="Search a scheme's parameters on a robustness study's perturbed plants "
        '(optuna, multi-objective: completion time and worst overshoot at p95, the limits at p99 '
        'as a constraint), the trials evaluated on dask.distributed. Ctrl-C or SIGTERM keeps the '
        'finished trials and exits 130 (143); --resume DIR continues.')
    p.add_argument('--study', help='the study file (its samples, seed and limit tolerance)')
    p.add_argument('--scheme', help='the scheme to tune (config/supervisor_NAME.yaml)')
    p.add_argument('--space', help='the space file: each parameter with its range')
    p.add_argument('--trials', type=int, default=None, help='trials in all (the first: the '
                   'defaults)')
    p.add_argument('--samples', type=int, default=None,
                   help="perturbed plants per trial and trajectory (the study's first M)")
    p.add_argument('--out', help='output directory (new or empty)')
    p.add_argument('--resume', metavar='DIR', default=None,
                   help='continue the search in DIR (with --trials, --scheduler, --workers only)')
    p.add_argument('--trajectory', action='append', default=None, metavar='NAME',
                   help="score on this trajectory of the study's only (repeatable; default: all "
                   'of them)')
    p.add_argument('--scheduler', default=None, metavar='ADDRESS',
                   help='an existing Dask scheduler (tcp://HOST:PORT); default: a LocalCluster')
    p.add_argument('--workers', type=int, default=None,
                   help='LocalCluster worker processes (default: the number of cores)')
    p.add_argument('--config', default=None, help='config directory (default: $WMR_ROOT/config)')
    p.add_argument('--params-file', action='append', default=[], metavar='FILE',
                   help='a further parameter file under every trial (repeatable)')
    return p


def _prepare(args) -> tuple[Search, str, bool]:
    """The search and its output folder from the arguments; whether it is new."""
    if args.resume:
        given = [f'--{k.replace("_", "-")}' for k in ('study', 'scheme', 'space', 'samples', 'out',
                                                     'trajectory', 'config')
                 if getattr(args, k) is not None] + (['--params-file'] if args.params_file else [])
        if given:
            raise TuneError(f'--resume takes the search from DIR/{TUNE_JSON}: not with '
                            f'{", ".join(given)}')
        path = os.path.join(args.resume, TUNE_JSON)
        try:
            with open(path, encoding='utf-8') as f:
                search = Search(**json.load(f))
        except OSError as exc:
            raise TuneError(f'--resume {args.resume}: cannot read {path} ({exc.strerror})') from None
        except (ValueError, TypeError) as exc:
            raise TuneError(f'--resume {args.resume}: {path} is not a search ({exc})') from None
        if args.trials is not None:
            search.trials = args.trials
        if not os.path.isfile(os.path.join(args.resume, JOURNAL)):
            raise TuneError(f'--resume {args.resume}: no {JOURNAL} there')
        return search, args.resume, False
    missing = [f'--{k}' for k in ('study', 'scheme', 'space', 'trials', 'samples', 'out')
               if getattr(args, k) is None]
    if missing:
        raise TuneError(f'{", ".join(missing)} required (or --resume DIR)')
    config = os.path.abspath(args.config or default_config_dir())
    try:
        study = load_study(args.study, config)
    except StudyError as exc:
        raise TuneError(str(exc)) from None
    for name in args.trajectory or ():
        if name not in study.trajectories:
            raise TuneError(f"--trajectory {name}: not one of the study's trajectories "
                            f"({', '.join(study.trajectories)})")
    search = Search(os.path.abspath(args.study), args.scheme, os.path.abspath(args.space),
                    args.trials, args.samples, list(args.trajectory or study.trajectories), config,
                    [os.path.abspath(f) for f in args.params_file])
    return search, args.out, True


def main(argv=None) -> int:
    args = parser().parse_args(argv)

    def fail(message: str) -> int:
        print(f'{PROG}: error: {message}', file=sys.stderr)
        return 2

    if args.workers is not None and args.workers < 1:
        return fail(f'--workers must be >= 1 (got {args.workers})')
    for name in ('trials', 'samples'):
        value = getattr(args, name)
        if value is not None and value < 1:
            return fail(f'--{name} must be >= 1 (got {value})')
    try:
        search, out, new = _prepare(args)
        study = load_study(search.study, search.config)
        dims = load_space(search.space)
        base = load_scenario(search.trajectories[0], search.scheme, search.config, search.extra)
        defaults = check_space(dims, base)
        if new:
            check_ends(dims, defaults, search.trajectories[0], search.scheme, search.config,
                       search.extra)
            check_output_dir(out, empty=True)
        else:
            check_output_dir(out, empty=False, what='--resume')
    except (TuneError, StudyError, OutputDirError) as exc:
        return fail(str(exc))
    except ConfigError as exc:
        return fail(exc.reason if exc.parameter == 'scheme' else str(exc))
    if unsupported(base):
        print(f'[{PROG}] {unsupported(base)}: its runs go through the scalar offline runner, '
              'about a hundred times slower', file=sys.stderr)
    if new:
        os.makedirs(out, exist_ok=True)
        with open(os.path.join(out, TUNE_JSON), 'w', encoding='utf-8') as f:
            json.dump(search.record(), f, indent=2)
    optuna_study = open_search(out, study.seed, search.trials, new)

    signals = Signals()
    interrupted = None
    try:
        with Cluster(args.scheduler, args.workers) as cluster:
            client = cluster.client
            try:
                workers = len(client.scheduler_info()['workers'])
                print(f'[{PROG}] scheme {search.scheme}: {search.trials} trials of '
                      f'{search.samples} perturbed plants on {", ".join(search.trajectories)} '
                      f'({len(dims)} parameters: {", ".join(d.key for d in dims)}) on {workers} '
                      f'worker(s) at {client.scheduler.address}', file=sys.stderr)
                run_trials(search, dims, defaults, optuna_study, client, workers, signals, base,
                           study)
            except Interrupted as stop:
                interrupted = stop
                cluster.interrupt()
    except SchedulerUnreachable as exc:
        return fail(str(exc))
    finally:
        signals.restore()
    best, rows = write_outputs(out, search, dims, optuna_study, base)
    if interrupted is not None:
        print(f'[{PROG}] interrupted ({interrupted}): {len(rows)} of {search.trials} trials kept '
              f'in {out}; scripts/tune.sh --resume {out} runs the other '
              f'{search.trials - len(rows)}', file=sys.stderr, flush=True)
        return 128 + interrupted.signum
    default = next(r for r in rows if r['default'])
    print(f"[{PROG}] defaults: completion p95 {default['completion_p95_s']:.3f} s, overshoot p95 "
          f"{100 * default['overshoot_p95_m']:.2f} cm, limits p99 "
          f"{default['limit_ratio_p99']:.3f}x")
    if best['default']:
        print(f'[{PROG}] no trial is better than the defaults on both objectives: best.yaml holds '
              f'the defaults; files in {out}')
    else:
        changes = ', '.join(f'{d.key} {best[d.key]:.4g} (default {defaults[d.key]:.4g})'
                            for d in dims)
        print(f"[{PROG}] best: trial {best['trial']}: completion p95 "
              f"{best['completion_p95_s']:.3f} s, overshoot p95 "
              f"{100 * best['overshoot_p95_m']:.2f} cm, limits p99 "
              f"{best['limit_ratio_p99']:.3f}x; {changes}; files in {out}")
    return 0


if __name__ == '__main__':
    # from the importable module (as monte_carlo): the tasks reach the workers by reference
    from wmr_robustness.tune import main as module_main
    sys.exit(module_main())
