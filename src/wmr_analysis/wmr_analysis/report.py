"""Reports: ``results.json``, the comparison table beside the paper's figures, and the PNG figures
(the paper's Figs. 5-8, tracking error, Lyapunov functions, wheel torques). Used alike for offline
runs and for bags (no rclpy).
"""
from __future__ import annotations

import json
import os
from typing import Iterable, Sequence

import numpy as np

from .metrics import METRIC_KEYS, PAPER, RunData

SCHEME_NAMES = {'1': 'Scheme 1 (hybrid)', '2': 'Scheme 2 (Controller 1 only)',
                '3': 'Scheme 3 (corner rate, turn ahead)'}


def results_document(metrics: Iterable[dict]) -> dict:
    """``{"runs": [...]}`` with the keys of ``METRIC_KEYS`` plus trajectory, scheme, completed."""
    runs = []
    for m in metrics:
        run = {'trajectory': m['trajectory'], 'scheme': m['scheme'], 'completed': m['completed']}
        run.update({key: m[key] for key in METRIC_KEYS})
        run['corner_overshoots_m'] = m.get('corner_overshoots_m', [])
        runs.append(run)
    return {'runs': runs}


def _fmt(value, digits=3):
    if value is None:
        return 'n/a'
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    if isinstance(value, float):
        return f'{value:.{digits}f}'
    return str(value)


def comparison_table(metrics: Sequence[dict]) -> str:
    """A Markdown table of every run beside the paper's completion time and average speed."""
    header = ('| trajectory | scheme | time [s] | paper [s] | avg speed [m/s] | paper [m/s] | '
              'max overshoot [m] | RMS path error [m] | switches | MLF held | max v [m/s] | '
              'max lat. acc. [m/s²] | max ang. acc. [rad/s²] |')
    lines = [header, '|' + '---|' * (header.count('|') - 1)]
    for m in metrics:
        paper = PAPER.get((m['trajectory'], m['scheme']), {})
        lines.append('| ' + ' | '.join([
            m['trajectory'], str(m['scheme']), _fmt(m['completion_time_s'], 2),
            _fmt(paper.get('completion_time_s'), 1), _fmt(m['average_speed_mps']),
            _fmt(paper.get('average_speed_mps')), _fmt(m['max_corner_overshoot_m']),
            _fmt(m['rms_path_error_m']), str(m['switch_count']), _fmt(m['mlf_condition_held']),
            _fmt(m['max_speed_mps']), _fmt(m['max_lateral_accel_mps2']),
            _fmt(m['max_angular_accel_radps2'])]) + ' |')
    return '\n'.join(lines)


def print_table(metrics: Sequence[dict]) -> str:
    """A plain-text table for the terminal."""
    cols = ('trajectory', 'scheme', 'time s', 'paper s', 'speed m/s', 'paper', 'overshoot m',
            'rms err m', 'switches', 'MLF', 'max v', 'max lat', 'max ang')
    rows = []
    for m in metrics:
        paper = PAPER.get((m['trajectory'], m['scheme']), {})
        rows.append((m['trajectory'], str(m['scheme']), _fmt(m['completion_time_s'], 2),
                     _fmt(paper.get('completion_time_s'), 1), _fmt(m['average_speed_mps']),
                     _fmt(paper.get('average_speed_mps')), _fmt(m['max_corner_overshoot_m']),
                     _fmt(m['rms_path_error_m']), str(m['switch_count']),
                     _fmt(m['mlf_condition_held']), _fmt(m['max_speed_mps']),
                     _fmt(m['max_lateral_accel_mps2']), _fmt(m['max_angular_accel_radps2'])))
    widths = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(cols)]
    out = ['  '.join(c.rjust(w) for c, w in zip(cols, widths))]
    out += ['  '.join(v.rjust(w) for v, w in zip(r, widths)) for r in rows]
    return '\n'.join(out)


# ----------------------------------------------------------------------------------------- figures

def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _corner_to_zoom(run: RunData):
    return run.corners[min(2, len(run.corners) - 1)] if run.corners else run.goal


def figure_references(runs: Sequence[RunData], path: str) -> None:
    """Fig. 5: the reference paths."""
    plt = _plt()
    seen = {}
    for run in runs:
        seen.setdefault(run.trajectory, run)
    fig, axes = plt.subplots(1, len(seen), figsize=(5 * len(seen), 4.5), squeeze=False)
    for ax, (name, run) in zip(axes[0], seen.items()):
        ax.plot(run.path[:, 0], run.path[:, 1], 'k-', lw=1.5)
        if run.corners:
            c = np.array(run.corners)
            ax.plot(c[:, 0], c[:, 1], 'o', ms=3, color='tab:red', label='corners')
        ax.set_title(f'reference: {name} ({run.length:g} m)')
        ax.set_aspect('equal')
        ax.set_xlabel('x [m]')
        ax.set_ylabel('y [m]')
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def figure_tracking(runs: Sequence[RunData], path: str, zoom: float = 0.8) -> None:
    """Figs. 6 and 7: P_c of every run against the reference, with a zoom on one corner."""
    plt = _plt()
    fig, (ax, az) = plt.subplots(1, 2, figsize=(11, 5))
    ref = runs[0]
    cx, cy = _corner_to_zoom(ref)
    for a in (ax, az):
        a.plot(ref.path[:, 0], ref.path[:, 1], 'k--', lw=1, label='reference')
    for run in runs:
        pc = run.pc
        label = SCHEME_NAMES.get(run.scheme, f'scheme {run.scheme}')
        for a in (ax, az):
            a.plot(pc[:, 0], pc[:, 1], lw=1.2, label=label)
        switches = [tr['stamp'] for tr in run.transitions]
        if switches:
            idx = np.searchsorted(run.t, switches)
            idx = idx[idx < len(run.t)]
            az.plot(pc[idx, 0], pc[idx, 1], 'x', color='tab:red', ms=7, label='switches')
    ax.set_title(f'{ref.trajectory}: P_c against the reference')
    az.set_xlim(cx - zoom, cx + zoom)
    az.set_ylim(cy - zoom, cy + zoom)
    az.set_title(f'zoom on the corner at ({cx:g}, {cy:g})')
    for a in (ax, az):
        a.set_aspect('equal')
        a.set_xlabel('x [m]')
        a.set_ylabel('y [m]')
        a.grid(alpha=0.3)
    az.legend(fontsize=8, loc='best')
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def figure_switching(run: RunData, path: str) -> None:
    """Fig. 8: the active mode over time."""
    plt = _plt()
    modes = list(run.lyapunov) or sorted(set(run.mode))
    level = {m: i for i, m in enumerate(modes)}
    fig, ax = plt.subplots(figsize=(10, 2.8))
    ax.step(run.t, [level.get(m, -1) for m in run.mode], where='post', lw=1.2)
    ax.set_yticks(range(len(modes)), modes)
    ax.set_xlabel('t [s]')
    ax.set_title(f'switching sequence: {run.trajectory}, scheme {run.scheme} '
                 f'({len(run.transitions)} switches)')
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def figure_errors(runs: Sequence[RunData], path: str) -> None:
    """Distance of P_c from the reference path, and each V_i, over time."""
    from wmr_trajectory.geometry import distance_to_polyline
    plt = _plt()
    fig, (ae, av) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=False)
    for run in runs:
        ae.plot(run.t, distance_to_polyline(run.pc, run.path), lw=1,
                label=f'{run.trajectory}, {SCHEME_NAMES.get(run.scheme, run.scheme)}')
    ae.set_ylabel('path error [m]')
    ae.set_xlabel('t [s]')
    ae.grid(alpha=0.3)
    ae.legend(fontsize=8)
    hybrid = next((r for r in runs if len(r.lyapunov) > 1), runs[0])
    for mode, values in hybrid.lyapunov.items():
        av.semilogy(hybrid.t, np.maximum(values, 1e-12), lw=1, label=f'V.{mode}')
    for tr in hybrid.transitions:
        av.axvline(tr['stamp'], color='grey', lw=0.4, alpha=0.5)
    av.set_ylabel('V')
    av.set_xlabel('t [s]')
    av.set_title(f'Lyapunov functions, {hybrid.trajectory}, scheme {hybrid.scheme} '
                 '(grey: switches)')
    av.grid(alpha=0.3)
    av.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def figure_torques(run: RunData, path: str) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 3.2))
    ax.plot(run.t, run.tau[:, 0], lw=0.8, label='tau_r')
    ax.plot(run.t, run.tau[:, 1], lw=0.8, label='tau_l')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('torque [N m]')
    ax.set_title(f'wheel torques: {run.trajectory}, scheme {run.scheme}')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_figures(runs: Sequence[RunData], out_dir: str) -> list[str]:
    """Every figure for ``runs`` into ``out_dir``; returns the file names."""
    os.makedirs(out_dir, exist_ok=True)
    names = []

    def save(fn, name, *args):
        fn(*args, os.path.join(out_dir, name))
        names.append(name)

    save(figure_references, 'fig5_references.png', runs)
    for trajectory in dict.fromkeys(r.trajectory for r in runs):
        group = [r for r in runs if r.trajectory == trajectory]
        save(figure_tracking, f'tracking_{trajectory}.png', group)
        for run in group:
            if run.transitions or len(run.lyapunov) > 1:
                save(figure_switching, f'switching_{trajectory}_scheme{run.scheme}.png', run)
        save(figure_errors, f'errors_lyapunov_{trajectory}.png', group)
        for run in group:
            save(figure_torques, f'torques_{trajectory}_scheme{run.scheme}.png', run)
    return names


def write_report(out_dir: str, metrics: Sequence[dict], runs: Sequence[RunData], title: str,
                 notes: str = '') -> str:
    """``results.json``, ``table.md``, the figures and ``report.md`` into ``out_dir``; returns
    the report's path."""
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, 'results.json'), 'w', encoding='utf-8') as f:
        json.dump(results_document(metrics), f, indent=2)
    table = comparison_table(metrics)
    with open(os.path.join(out_dir, 'table.md'), 'w', encoding='utf-8') as f:
        f.write(table + '\n')
    figures = write_figures(runs, out_dir)
    lines = [f'# {title}', '', table, '']
    if notes:
        lines += [notes, '']
    lines += [f'![{name}]({name})' for name in figures]
    path = os.path.join(out_dir, 'report.md')
    with open(path, 'w', encoding='utf-8') as f:
        f.write('\n'.join(lines) + '\n')
    return path
