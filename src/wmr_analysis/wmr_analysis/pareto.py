"""The experiments' list of schemes, Scheme 3's sweep of its corner rate, and the Pareto front of
completion time (at rest at the goal: ``completion_time_s``) against worst corner overshoot (no
rclpy); the time the goal was first reached, moving or not, goes beside it.

``config/experiment.yaml`` is the one home of the list of schemes the experiments run and of the
sweep::

    experiment:
      schemes: ["1", "2", "3", "nav2_peer"]   # each config/supervisor_<NAME>.yaml
      pareto:
        scheme: "3"                           # the scheme whose parameter is swept
        edge: slow                            # the edge whose corner_rate reset is swept
        corner_rates: [0.25, 0.5, 0.75, 1.0]

On the command line (``scripts/offline_experiment.sh`` calls it; exit status 2 and one line for
bad input)::

    python -m wmr_analysis.pareto schemes [--config DIR]   # the listed schemes that exist, one a
                                                           # line; one line on stderr per skipped one
    python -m wmr_analysis.pareto sweep --out DIR [--config DIR] [--workers N]
    python -m wmr_analysis.pareto front --out DIR [--config DIR]

``sweep`` runs the swept scheme on both staircases at every corner rate but its own (its own is a
row of the experiment's ``results.json``) with the offline runner, ``N`` runs at a time, into
``DIR/pareto_sweep.json``. ``front`` reads ``DIR/results.json`` (every scheme the experiment ran),
``DIR/summary.json`` (the variants, when they ran) and the sweep, and writes ``DIR/pareto.png``
(both staircases), ``DIR/pareto.md`` (the table, with the target of Scheme 3 against the line
joining Scheme 1 and Scheme 2) and ``DIR/pareto.json``. Every scheme present in the results is
plotted, whatever its name.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Sequence

import yaml

from wmr_common.params import ConfigError, default_config_dir
from wmr_common.protocol import ResetError, parse_rate_reset

EXPERIMENT_FILE = 'experiment.yaml'
TRAJECTORIES = ('sparse', 'dense')
LIMIT_MARGIN = 1.02          # a limit counts as kept within +2 %
VARIANT_RUNS = ('unlimited_turn', 'paper_controllers', 'half_period')  # keys of summary.json


def load_experiment(config_dir: str) -> dict[str, Any]:
    """The validated content of ``config/experiment.yaml``: ``schemes`` (list of str),
    ``pareto_scheme`` (str), ``pareto_edge`` (str), ``corner_rates`` (list of float in (0, 1]).

    Raises ConfigError naming the entry."""
    path = os.path.join(config_dir, EXPERIMENT_FILE)
    try:
        with open(path, encoding='utf-8') as f:
            doc = yaml.safe_load(f) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError('experiment', f'cannot read {path}: {exc}') from None
    experiment = doc.get('experiment') if isinstance(doc, dict) else None
    if not isinstance(experiment, dict):
        raise ConfigError('experiment', f'{path} has no experiment: section')
    schemes = experiment.get('schemes')
    if (not isinstance(schemes, list) or not schemes
            or not all(isinstance(s, str) and s for s in schemes)):
        raise ConfigError('experiment.schemes', 'must be a non-empty list of scheme names '
                          '(strings, quoted: "1")')
    pareto = experiment.get('pareto') or {}
    if not isinstance(pareto, dict):
        raise ConfigError('experiment.pareto', 'must be a mapping')
    scheme, edge = pareto.get('scheme', '3'), pareto.get('edge', 'slow')
    if not isinstance(scheme, str) or not isinstance(edge, str):
        raise ConfigError('experiment.pareto', 'scheme and edge must be strings')
    rates = pareto.get('corner_rates', [])
    if (not isinstance(rates, list) or not all(
            isinstance(r, (int, float)) and not isinstance(r, bool) and 0.0 < r <= 1.0
            for r in rates)):
        raise ConfigError('experiment.pareto.corner_rates', 'must be a list of numbers in (0, 1]')
    return {'schemes': list(dict.fromkeys(schemes)), 'pareto_scheme': scheme,
            'pareto_edge': edge, 'corner_rates': sorted({float(r) for r in rates})}


def experiment_schemes(config_dir: str) -> tuple[list[str], list[str]]:
    """The schemes of ``config/experiment.yaml`` whose automaton file exists, and those without
    one (skipped), each in the listed order."""
    from wmr_supervisor.schemes import scheme_names
    present = set(scheme_names(config_dir))
    listed = load_experiment(config_dir)['schemes']
    return [s for s in listed if s in present], [s for s in listed if s not in present]


# --- the sweep -----------------------------------------------------------------------------------
def _swept_resets(config_dir: str, scheme: str, edge: str) -> tuple[list[str], float]:
    """The resets of ``edge`` of ``scheme`` and the corner rate they set."""
    from wmr_scenario.scenario import load_scenario
    automaton = load_scenario('dense', scheme, config_dir).automaton
    found = [e for e in automaton.edges if e.name == edge]
    if not found:
        raise ConfigError('experiment.pareto.edge', f'scheme {scheme!r} has no edge {edge!r}')
    resets = list(found[0].reset)
    parsed = [parse_rate_reset(r)[1] for r in resets if parse_rate_reset(r)[0]]
    rates = [r for r in parsed if r is not None]
    if len(rates) != 1:
        raise ConfigError('experiment.pareto.edge', f'edge {edge!r} of scheme {scheme!r} sets no '
                          'corner rate (a corner_rate <r> reset)')
    return resets, rates[0]


def _rate_file(out: str, scheme: str, edge: str, resets: Sequence[str], rate: float) -> str:
    """A parameter file that replaces the corner rate of ``edge``'s resets by ``rate``."""
    new = [f'corner_rate {rate:g}' if parse_rate_reset(r)[1] is not None else r for r in resets]
    path = os.path.join(out, 'pareto_params', f'scheme{scheme}_corner_rate_{rate:g}.yaml')
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump({'/**/supervisor': {'ros__parameters': {'automaton': {'edge': {
            edge: {'reset': new}}}}}}, f)
    return path


def _run_one(job: tuple[str, str, str, str, float]) -> dict:
    from wmr_analysis.offline import run_metrics
    from wmr_scenario.scenario import load_scenario
    config_dir, trajectory, scheme, params, rate = job
    metrics, _ = run_metrics(load_scenario(trajectory, scheme, config_dir, [params]))
    metrics['corner_rate'] = rate
    return metrics


def sweep(config_dir: str, out: str, workers: int = 2, progress=print) -> list[dict]:
    """Run the swept scheme at each corner rate of the sweep but its own, on both staircases;
    the metrics of every run (each with ``corner_rate``), written to ``out/pareto_sweep.json``."""
    from wmr_supervisor.schemes import scheme_names
    experiment = load_experiment(config_dir)
    scheme, edge = experiment['pareto_scheme'], experiment['pareto_edge']
    os.makedirs(out, exist_ok=True)
    if scheme not in scheme_names(config_dir):
        progress(f'[pareto] skipping the sweep: no config/supervisor_{scheme}.yaml')
        with open(os.path.join(out, 'pareto_sweep.json'), 'w', encoding='utf-8') as f:
            json.dump({'scheme': scheme, 'edge': edge, 'own_corner_rate': None, 'runs': []}, f)
        return []
    resets, own = _swept_resets(config_dir, scheme, edge)
    jobs = []
    for rate in experiment['corner_rates']:
        if rate == own:
            continue
        params = _rate_file(out, scheme, edge, resets, rate)
        jobs += [(config_dir, trajectory, scheme, params, rate) for trajectory in TRAJECTORIES]
    results = []

    def report(m):
        results.append(m)
        progress(f"[pareto] {m['trajectory']:6s} scheme {scheme} corner_rate {m['corner_rate']:g}: "
                 f"{'complete (at rest) at %.2f s' % m['completion_time_s'] if m['completed'] else 'NOT complete'}"
                 f", worst overshoot {m['max_corner_overshoot_m']:.3f} m", flush=True)

    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for m in pool.map(_run_one, jobs):
                report(m)
    else:
        for job in jobs:
            report(_run_one(job))
    document = {'scheme': scheme, 'edge': edge, 'own_corner_rate': own, 'runs': results}
    with open(os.path.join(out, 'pareto_sweep.json'), 'w', encoding='utf-8') as f:
        json.dump(document, f, indent=2)
    return results


# --- the front -----------------------------------------------------------------------------------
def limits_kept(m: dict, limits) -> bool:
    """Every measured maximum within +2 % of its limit."""
    return (m['max_speed_mps'] <= LIMIT_MARGIN * limits.max_speed
            and m['max_lateral_accel_mps2'] <= LIMIT_MARGIN * limits.max_lateral_accel
            and m['max_angular_accel_radps2'] <= LIMIT_MARGIN * limits.max_angular_accel)


def line_value(a: tuple[float, float], b: tuple[float, float], t: float) -> float:
    """The value at time ``t`` of the straight line through the points ``a`` and ``b`` (time,
    overshoot) -- extrapolated beyond them."""
    (t1, o1), (t2, o2) = a, b
    return o1 + (o2 - o1) * (t - t1) / (t2 - t1)


def points(results: dict, summary: dict | None, swept: dict | None, limits) -> list[dict]:
    """Every point of the front: the experiment's runs, the sweep's, the variants'. Each a dict
    with trajectory, scheme, label, family (``main``, ``sweep``, or the variant's name),
    completed, time (at rest at the goal), reached (the goal first reached, moving or not; None for
    results written before it), goal_overshoot (past the goal), overshoot (the worst corner's),
    limits_kept, mlf_held, corner_rate (or None), and for the
    completed main and sweep runs ``on_front`` (no other such run of the staircase as fast and as
    accurate and better in one)."""
    rows = []

    def add(m: dict, label: str, family: str, rate=None):
        rows.append({
            'trajectory': m['trajectory'], 'scheme': str(m['scheme']), 'label': label,
            'family': family, 'completed': bool(m['completed']),
            'time': m['completion_time_s'], 'reached': m.get('goal_reached_time_s'),
            'goal_overshoot': m.get('goal_overshoot_m'), 'overshoot': m['max_corner_overshoot_m'],
            'limits_kept': limits_kept(m, limits), 'mlf_held': bool(m['mlf_condition_held']),
            'corner_rate': rate})

    own = swept.get('own_corner_rate') if swept else None
    swept_scheme = swept.get('scheme') if swept else None
    for m in results.get('runs', []):
        scheme = str(m['scheme'])
        rate = own if scheme == swept_scheme else None
        add(m, f'{scheme} (r = {rate:g})' if rate is not None else scheme, 'main', rate)
    for m in (swept or {}).get('runs', []):
        add(m, f"{m['scheme']} (r = {m['corner_rate']:g})", 'sweep', m['corner_rate'])
    for variant in VARIANT_RUNS:
        for m in (summary or {}).get(variant, []):
            add(m, f"{m['scheme']}, {variant}", variant)
    for traj in TRAJECTORIES:
        mine = [r for r in rows if r['trajectory'] == traj and r['completed']
                and r['family'] in ('main', 'sweep')]   # the variants are explanations, not rivals
        for r in mine:
            r['on_front'] = not any(
                o is not r and o['time'] <= r['time'] and o['overshoot'] <= r['overshoot']
                and (o['time'] < r['time'] or o['overshoot'] < r['overshoot']) for o in mine)
    return rows


def targets(rows: Sequence[dict], scheme: str) -> list[dict]:
    """For every completed run of ``scheme`` (main and sweep): the line through Scheme 1 and
    Scheme 2 (main runs) of its trajectory at its completion time, half of it, and whether its
    worst overshoot is within that half, its limits within +2 % and the MLF condition held."""
    out = []
    for traj in TRAJECTORIES:
        ends = {r['scheme']: r for r in rows
                if r['trajectory'] == traj and r['family'] == 'main' and r['completed']}
        if '1' not in ends or '2' not in ends:
            continue
        a = (ends['1']['time'], ends['1']['overshoot'])
        b = (ends['2']['time'], ends['2']['overshoot'])
        for r in rows:
            if r['trajectory'] != traj or r['scheme'] != scheme or r['family'] not in ('main', 'sweep') \
                    or not r['completed']:
                continue
            line = line_value(a, b, r['time'])
            out.append({**r, 'line': line, 'half_line': 0.5 * line,
                        'target_met': r['overshoot'] <= 0.5 * line and r['limits_kept']
                        and r['mlf_held'],
                        'stretch_met': r['time'] < ends['1']['time']
                        and r['overshoot'] < ends['2']['overshoot'] / 5.0})
    return out


def _fmt(value, digits=3) -> str:
    if value is None:
        return 'n/a'
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    return f'{value:.{digits}f}'


def table(rows: Sequence[dict], goals: Sequence[dict]) -> str:
    """The Markdown table of every point, the target of the swept scheme beside its rows."""
    goal = {(g['trajectory'], g['label']): g for g in goals}
    lines = ['| trajectory | run | completed | at rest [s] | reached [s] | past the goal [m] | '
             'worst overshoot [m] | limits within 2 % '
             '| MLF held | on the front | line 1-2 at this time [m] | target (half) [m] | '
             'target met | stretch met |', '|' + '---|' * 14]
    key = {'main': 0, 'sweep': 1}
    for r in sorted(rows, key=lambda r: (r['trajectory'] != 'sparse', key.get(r['family'], 2),
                                         r['time'] if r['completed'] else math.inf)):
        g = goal.get((r['trajectory'], r['label']))
        lines.append('| ' + ' | '.join([
            r['trajectory'], r['label'], _fmt(r['completed']), _fmt(r['time'], 2),
            _fmt(r.get('reached'), 2), _fmt(r.get('goal_overshoot')), _fmt(r['overshoot']), _fmt(r['limits_kept']),
            _fmt(r['mlf_held']),
            _fmt(r.get('on_front')) if r['completed'] else 'n/a',
            _fmt(g['line']) if g else '', _fmt(g['half_line']) if g else '',
            _fmt(g['target_met']) if g else '', _fmt(g['stretch_met']) if g else '']) + ' |')
    return '\n'.join(lines)


# Where a point's label may go, in points from the point (first choice first): right, left,
# above, below and the corners further out.
LABEL_OFFSETS = ((5, 3), (5, -10), (-5, 3), (-5, -10), (0, 9), (0, -15), (12, 12), (12, -20),
                 (-12, 12), (-12, -20))


def _place_labels(ax, items) -> list:
    """Annotate each (text, x, y) of ``items`` beside its point at the first of
    :data:`LABEL_OFFSETS` where it overlaps neither a label placed before nor the legend, and
    stays inside the axes (the first offset if none does); the annotations."""
    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    taken = []
    legend = ax.get_legend()
    if legend is not None:
        taken.append(legend.get_window_extent(renderer))
    inside = ax.get_window_extent(renderer)
    placed = []
    for text, x, y in sorted(items, key=lambda item: (item[1], item[2])):
        for k, (dx, dy) in enumerate(LABEL_OFFSETS):
            note = ax.annotate(text, (x, y), fontsize=7, xytext=(dx, dy), textcoords='offset points',
                               ha='left' if dx >= 0 else 'right')
            box = note.get_window_extent(renderer)
            fits = (box.x0 >= inside.x0 and box.x1 <= inside.x1 and box.y0 >= inside.y0
                    and box.y1 <= inside.y1)
            if fits and not any(box.overlaps(other) for other in taken):
                break
            note.remove()
        else:  # nowhere free: the first place
            dx, dy = LABEL_OFFSETS[0]
            note = ax.annotate(text, (x, y), fontsize=7, xytext=(dx, dy),
                               textcoords='offset points')
            box = note.get_window_extent(renderer)
        taken.append(box)
        placed.append(note)
    return placed


def plot(rows: Sequence[dict], path: str, swept_scheme: str):
    """``pareto.png``: per staircase, completion time (at rest at the goal) against worst
    overshoot for every point, a thin line back to the time the goal was first reached; the swept
    scheme's family joined by a line, the line through Scheme 1 and Scheme 2 dashed and half of it
    dotted; each label where it overlaps no other (:func:`_place_labels`). The figure (closed)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.5))
    labelled: dict = {}  # axes -> the points that get a label
    markers = {'main': 'o', 'sweep': 's', 'unlimited_turn': '^', 'paper_controllers': 'v',
               'half_period': 'x'}
    schemes = sorted({r['scheme'] for r in rows})
    colours = {s: plt.cm.tab10(i % 10) for i, s in enumerate(schemes)}
    for ax, traj in zip(axes, TRAJECTORIES):
        mine = [r for r in rows if r['trajectory'] == traj and r['completed']]
        family = sorted((r for r in mine if r['scheme'] == swept_scheme
                         and r['family'] in ('main', 'sweep')), key=lambda r: r['time'])
        if family:
            ax.plot([r['time'] for r in family], [r['overshoot'] for r in family], '-',
                    color=colours[swept_scheme], lw=1, alpha=0.6)
        labelled[ax] = []
        for r in mine:
            if r.get('reached') is not None and r['family'] in ('main', 'sweep'):
                ax.plot([r['reached'], r['time']], [r['overshoot']] * 2, '-', color='grey',
                        lw=0.8, alpha=0.6)
                ax.plot(r['reached'], r['overshoot'], '|', color='grey', ms=6)
            ax.plot(r['time'], r['overshoot'], markers.get(r['family'], 'd'),
                    color=colours[r['scheme']], ms=7 if r['family'] == 'main' else 6,
                    mfc='none' if r['family'] not in ('main', 'sweep') else colours[r['scheme']])
            if r['family'] in ('main', 'sweep'):  # a variant: its marker and colour say it
                labelled[ax].append(r)
        ends = {r['scheme']: r for r in mine if r['family'] == 'main'}
        if '1' in ends and '2' in ends:
            a = (ends['1']['time'], ends['1']['overshoot'])
            b = (ends['2']['time'], ends['2']['overshoot'])
            times = [min(r['time'] for r in mine), max(r['time'] for r in mine)]
            ax.plot(times, [line_value(a, b, t) for t in times], '--', color='grey', lw=1,
                    label='line Scheme 1 - Scheme 2')
            ax.plot(times, [0.5 * line_value(a, b, t) for t in times], ':', color='grey', lw=1,
                    label='half of it (Scheme 3 target)')
        for s in schemes:
            ax.plot([], [], 'o', color=colours[s], label=f'scheme {s}')
        for kind, marker in markers.items():
            if any(r['family'] == kind for r in mine) and kind != 'main':
                # as the points are drawn: the sweep's filled, the variants' hollow
                ax.plot([], [], marker, color='k', mfc='k' if kind == 'sweep' else 'none',
                        label=kind)
        ax.set_title(f'{traj} staircase')
        ax.plot([], [], '|-', color='grey', lw=0.8, label='from the goal reached to at rest')
        ax.set_xlabel('completion time, at rest at the goal [s]')
        ax.set_ylabel('worst corner overshoot [m]')
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc='upper right')
    fig.suptitle('Completion time (at rest at the goal) against worst corner overshoot '
                 '(lower left is better)')
    fig.tight_layout()
    for ax, rows_of_ax in labelled.items():  # once the layout is final: the extents hold
        _place_labels(ax, [(r['label'], r['time'], r['overshoot']) for r in rows_of_ax])
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return fig


def front(config_dir: str, out: str) -> str:
    """Write ``pareto.png``, ``pareto.md`` and ``pareto.json`` into ``out`` from its results;
    returns the table."""
    from wmr_scenario.scenario import load_scenario
    with open(os.path.join(out, 'results.json'), encoding='utf-8') as f:
        results = json.load(f)
    summary = swept = None
    if os.path.exists(os.path.join(out, 'summary.json')):
        with open(os.path.join(out, 'summary.json'), encoding='utf-8') as f:
            summary = json.load(f)
    if os.path.exists(os.path.join(out, 'pareto_sweep.json')):
        with open(os.path.join(out, 'pareto_sweep.json'), encoding='utf-8') as f:
            swept = json.load(f)
    swept_scheme = load_experiment(config_dir)['pareto_scheme']
    limits = load_scenario('dense', '1', config_dir).limits
    rows = points(results, summary, swept, limits)
    goals = targets(rows, swept_scheme)
    text = table(rows, goals)
    plot(rows, os.path.join(out, 'pareto.png'), swept_scheme)
    with open(os.path.join(out, 'pareto.md'), 'w', encoding='utf-8') as f:
        f.write('# Pareto front: completion time against worst corner overshoot\n\n'
                'Completion time: the robot at rest at the goal (|v| < scenario.rest_speed, |omega| < '
                'scenario.rest_rate, P_c within scenario.goal_tolerance); "reached": P_c first '
                'within the tolerance, moving or not; "past the goal": how far P_c went beyond it '
                'along the last leg.\n\n'
                f'Target of scheme {swept_scheme}: worst overshoot at most half the line through '
                'Scheme 1 and Scheme 2 at its completion time, every limit within +2 %, MLF held '
                'at every switch. Stretch: faster than Scheme 1 and under a fifth of Scheme 2\'s '
                'overshoot. "on the front": no other point of the staircase is as fast and as '
                'accurate and better in one.\n\n' + text + '\n')
    with open(os.path.join(out, 'pareto.json'), 'w', encoding='utf-8') as f:
        json.dump({'points': rows, 'targets': goals}, f, indent=2)
    return text


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        allow_abbrev=False, prog='python -m wmr_analysis.pareto', description=(
            "The experiments' schemes (config/experiment.yaml), Scheme 3's sweep and the Pareto front."))
    sub = parser.add_subparsers(dest='command', required=True)
    commands = [sub.add_parser('schemes', allow_abbrev=False,
                               help='the listed schemes whose automaton file exists'),
                sub.add_parser('sweep', allow_abbrev=False,
                               help="run the sweep of the swept scheme's corner rate"),
                sub.add_parser('front', allow_abbrev=False,
                               help='write pareto.png, pareto.md, pareto.json')]
    for command in commands:
        command.add_argument('--config', default=None,
                             help='config directory (default: $WMR_ROOT/config)')
    for command in commands[1:]:
        command.add_argument('--out', required=True, help="the experiment's output directory")
    commands[1].add_argument('--workers', type=int, default=2, help='runs at a time (default 2)')
    args = parser.parse_args(argv)
    config_dir = args.config or default_config_dir()
    try:
        if args.command == 'schemes':
            present, missing = experiment_schemes(config_dir)
            for scheme in missing:
                print(f'[experiment] skipping scheme {scheme}: no config/supervisor_{scheme}.yaml '
                      'yet', file=sys.stderr)
            for scheme in present:
                print(scheme)
        elif args.command == 'sweep':
            sweep(config_dir, args.out, max(1, args.workers))
        else:
            if not os.path.exists(os.path.join(args.out, 'results.json')):
                print(f'pareto: error: no results.json in {args.out} (run the experiment first)',
                      file=sys.stderr)
                return 2
            print(front(config_dir, args.out))
            print(f"\npareto: {os.path.join(args.out, 'pareto.png')}, "
                  f"{os.path.join(args.out, 'pareto.md')}")
    except (ConfigError, ResetError) as exc:
        print(f'pareto: error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
