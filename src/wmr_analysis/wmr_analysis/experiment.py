"""The paper's experiment: Scheme 1 and Scheme 2 on the sparse and dense staircases (Fig. 5), with
the same limits and friction, and a report beside the paper's figures.

``python -m wmr_analysis.experiment offline --out DIR`` composes the cores without ROS (the offline
runner); it also runs the variants that explain the differences from the paper (the turn on the
spot not held to 3 rad/s^2; the controllers without disturbance compensation) and the convergence
check (half the control period).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

from wmr_common.params import ConfigError

from .metrics import METRIC_KEYS
from .offline_runner import run_metrics
from .report import comparison_table, print_table, write_report
from .scenario import default_config_dir, load_scenario

RUNS = (('sparse', 1), ('sparse', 2), ('dense', 1), ('dense', 2))
VARIANTS = {
    'unlimited_turn': 'turn on the spot not held to 3 rad/s^2 (Controller 2 only)',
    'paper_controllers': 'controllers as printed: no disturbance compensation',
}


def offline_runs(config_dir: str, extra=(), runs=RUNS, progress=print):
    metrics, data = [], []
    for trajectory, scheme in runs:
        started = time.perf_counter()
        cfg = load_scenario(trajectory, scheme, config_dir, extra)
        m, run = run_metrics(cfg)
        progress(f'[offline] {trajectory:6s} scheme {scheme}: '
                 f"{'complete' if m['completed'] else 'NOT complete'} at "
                 f"t={run.data.t[-1]:.2f} s of simulated time, {time.perf_counter() - started:.1f} s wall")
        metrics.append(m)
        data.append(run.data)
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


def run_offline(out: str, config_dir: str, with_variants: bool = True) -> int:
    os.makedirs(out, exist_ok=True)
    started = time.perf_counter()
    metrics, data = offline_runs(config_dir)
    elapsed = time.perf_counter() - started
    notes = [f'Offline runner, {elapsed:.1f} s wall for the four runs.']
    summary = {'main': metrics, 'wall_time_s': elapsed}
    if with_variants:
        for name, text in VARIANTS.items():
            variant = os.path.join(config_dir, 'variants', f'{name}.yaml')
            vm, _ = offline_runs(config_dir, [variant])
            summary[name] = vm
            notes += ['', f'## Variant: {text} (`config/variants/{name}.yaml`)', '',
                      comparison_table(vm)]
        half_file = os.path.join(config_dir, 'variants', 'half_period.yaml')
        hm, _ = offline_runs(config_dir, [half_file])
        table, worst = convergence(metrics, hm)
        summary['half_period'] = hm
        summary['convergence_worst_relative_change'] = worst
        notes += ['', '## Convergence: half the control period and physics substep '
                  '(`config/variants/half_period.yaml`)',
                  '', 'Relative change of each figure:', '', table, '',
                  f'Largest change: {100 * worst:.2f} %.']
    report = write_report(out, metrics, data, 'Offline experiment: Scheme 1 and Scheme 2 on the '
                          'staircases of Fig. 5', '\n'.join(notes))
    with open(os.path.join(out, 'summary.json'), 'w', encoding='utf-8') as f:
        json.dump(summary, f, indent=2)
    print()
    print(print_table(metrics))
    print(f'\nreport: {report}')
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='experiment', description=__doc__.split('\n\n')[0])
    sub = parser.add_subparsers(dest='mode', required=True)
    off = sub.add_parser('offline', help='compose the cores without ROS')
    off.add_argument('--out', required=True, help='report directory')
    off.add_argument('--config', default=None, help='config directory (default $WMR_ROOT/config)')
    off.add_argument('--no-variants', action='store_true', help='only the four main runs')
    args = parser.parse_args(argv)
    try:
        return run_offline(args.out, args.config or default_config_dir(), not args.no_variants)
    except ConfigError as exc:
        print(f'experiment: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
