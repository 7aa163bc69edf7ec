"""Reports: ``results.json``, the comparison table beside the paper's figures, and the PNG figures
(the paper's Figs. 5-8, tracking error, Lyapunov functions, v, omega and the accelerations
against their limits, heading and heading error, wheel torques). Used alike for offline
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


DEFINITIONS = ('"at rest": the run\'s completion, the first step at which the reference has '
               'ended, P_c is within scenario.goal_tolerance of the goal and |v| < '
               'scenario.rest_speed, |omega| < scenario.rest_rate; "reached": the first step at '
               'which P_c is within the tolerance, moving or not (the paper\'s "time to reach the '
               'goal"); "past the goal": the largest distance P_c went beyond the goal along the '
               'last leg after reaching it. The other figures cover the run up to its completion.')


def _fmt(value, digits=3):
    if value is None:
        return 'n/a'
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    if isinstance(value, float):
        return f'{value:.{digits}f}'
    return str(value)


def comparison_table(metrics: Sequence[dict]) -> str:
    """A Markdown table of every run beside the paper's completion time and average speed: the
    time at rest at the goal (the run's completion), the time the goal was first reached (moving
    or not: the paper's "time to reach the goal"), the paper's; the average speed to each (path
    length over the time), the paper's; how far P_c went past the goal; the other figures."""
    header = ('| trajectory | scheme | at rest [s] | reached [s] | paper [s] | avg speed [m/s] | '
              'to reached [m/s] | paper [m/s] | past the goal [m] | '
              'max overshoot [m] | RMS path error [m] | switches | MLF held | max v [m/s] | '
              'max lat. acc. [m/s²] | max ang. acc. [rad/s²] |')
    notes = any(m.get('note') for m in metrics)
    if notes:
        header += ' note |'
    lines = [header, '|' + '---|' * (header.count('|') - 1)]
    for m in metrics:
        paper = PAPER.get((m['trajectory'], m['scheme']), {})
        scheme = str(m['scheme']) + (f" ({m['variant']})" if m.get('variant') else '')
        lines.append('| ' + ' | '.join([
            m['trajectory'], scheme, _fmt(m['completion_time_s'], 2),
            _fmt(m.get('goal_reached_time_s'), 2), _fmt(paper.get('completion_time_s'), 1),
            _fmt(m['average_speed_mps']), _fmt(m.get('goal_reached_average_speed_mps')),
            _fmt(paper.get('average_speed_mps')), _fmt(m.get('goal_overshoot_m')),
            _fmt(m['max_corner_overshoot_m']),
            _fmt(m['rms_path_error_m']), str(m['switch_count']), _fmt(m['mlf_condition_held']),
            _fmt(m['max_speed_mps']), _fmt(m['max_lateral_accel_mps2']),
            _fmt(m['max_angular_accel_radps2'])] + ([m.get('note', '')] if notes else [])) + ' |')
    return '\n'.join(lines)


def print_table(metrics: Sequence[dict]) -> str:
    """A plain-text table for the terminal."""
    cols = ('trajectory', 'scheme', 'at rest s', 'reached s', 'paper s', 'speed m/s', 'paper',
            'past goal m', 'overshoot m', 'rms err m', 'switches', 'MLF', 'max v', 'max lat',
            'max ang')
    rows = []
    for m in metrics:
        paper = PAPER.get((m['trajectory'], m['scheme']), {})
        scheme = str(m['scheme']) + (f" ({m['variant']})" if m.get('variant') else '')
        rows.append((m['trajectory'], scheme, _fmt(m['completion_time_s'], 2),
                     _fmt(m.get('goal_reached_time_s'), 2),
                     _fmt(paper.get('completion_time_s'), 1), _fmt(m['average_speed_mps']),
                     _fmt(paper.get('average_speed_mps')), _fmt(m.get('goal_overshoot_m')),
                     _fmt(m['max_corner_overshoot_m']),
                     _fmt(m['rms_path_error_m']), str(m['switch_count']),
                     _fmt(m['mlf_condition_held']), _fmt(m['max_speed_mps']),
                     _fmt(m['max_lateral_accel_mps2']), _fmt(m['max_angular_accel_radps2'])))
    widths = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(cols)]
    out = ['  '.join(c.rjust(w) for c, w in zip(cols, widths))]
    out += ['  '.join(v.rjust(w) for v, w in zip(r, widths)) for r in rows]
    return '\n'.join(out)


# ----------------------------------------------------------------------------------------- figures
# Each figure_* function builds and returns a matplotlib Figure (tests inspect its Axes);
# write_figures saves and closes them.

LIMIT_STYLE = {'color': 'tab:red', 'ls': '--', 'lw': 0.9}
SWITCH_STYLE = {'color': 'grey', 'lw': 0.4, 'alpha': 0.5}


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _scheme_label(scheme) -> str:
    return SCHEME_NAMES.get(str(scheme), f'scheme {scheme}')


def _corner_to_zoom(run: RunData):
    return run.corners[min(2, len(run.corners) - 1)] if run.corners else run.goal


def _draw_bound(ax, bound, label: str) -> None:
    """The lines +-bound, labelled once; nothing for ``bound`` None."""
    if bound is None:
        return
    ax.axhline(bound, label=label, **LIMIT_STYLE)
    ax.axhline(-bound, **LIMIT_STYLE)


def _draw_switches(ax, run: RunData) -> bool:
    """A grey vertical line at each switch; whether there was one."""
    for tr in run.transitions:
        ax.axvline(tr['stamp'], **SWITCH_STYLE)
    return bool(run.transitions)


def _legend_outside(ax) -> None:
    """The axes' legend to the right of the axes, over no data."""
    ax.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.005, 1.0), borderaxespad=0.0)


def _switch_note(run: RunData) -> str:
    return ' (grey: switches)' if run.transitions else ''


def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def angular_acceleration(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    """(t, d omega/dt): the difference of omega over each period, at the end of the period (the
    same definition as ``max_angular_accel_radps2``)."""
    if len(run.t) < 2:
        return run.t[:0], run.t[:0]
    return run.t[1:], np.diff(run.omega) / run.period


def figure_references(runs: Sequence[RunData]):
    """Fig. 5: the reference paths."""
    plt = _plt()
    seen: dict = {}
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
    return fig


def figure_tracking(runs: Sequence[RunData], zoom: float = 0.8):
    """Figs. 6 and 7: P_c of every run against the reference, with a zoom on one corner. The
    legend is the figure's, below both panels, so it hides no line."""
    plt = _plt()
    fig, (ax, az) = plt.subplots(1, 2, figsize=(11, 5.6), layout='constrained')
    ref = runs[0]
    cx, cy = _corner_to_zoom(ref)
    for a in (ax, az):
        a.plot(ref.path[:, 0], ref.path[:, 1], 'k--', lw=1, label='reference')
    switched = False
    for run in runs:
        pc = run.pc
        for a in (ax, az):
            a.plot(pc[:, 0], pc[:, 1], lw=1.2, label=_scheme_label(run.scheme))
        switches = [tr['stamp'] for tr in run.transitions]
        if switches:
            idx = np.searchsorted(run.t, switches)
            idx = idx[idx < len(run.t)]
            az.plot(pc[idx, 0], pc[idx, 1], 'x', color='tab:red', ms=7,
                    label=None if switched else 'switches')
            switched = True
    ax.set_title(f'{ref.trajectory}: P_c against the reference')
    az.set_xlim(cx - zoom, cx + zoom)
    az.set_ylim(cy - zoom, cy + zoom)
    az.set_title(f'zoom on the corner at ({cx:g}, {cy:g})')
    for a in (ax, az):
        a.set_aspect('equal')
        a.set_xlabel('x [m]')
        a.set_ylabel('y [m]')
        a.grid(alpha=0.3)
    handles, labels = az.get_legend_handles_labels()
    fig.legend(handles, labels, loc='outside lower center', ncol=len(labels), fontsize=8,
               frameon=False)
    return fig


def figure_switching(run: RunData):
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
    return fig


def identical_curves(curves: dict) -> list[tuple[list[str], np.ndarray]]:
    """``curves`` (name -> values) grouped by equal values, in order of first appearance:
    [(names, values)]."""
    groups: list[tuple[list[str], np.ndarray]] = []
    for name, values in curves.items():
        same = next((g for g in groups if np.array_equal(g[1], values)), None)
        if same is None:
            groups.append(([name], np.asarray(values)))
        else:
            same[0].append(name)
    return groups


def figure_errors(runs: Sequence[RunData]):
    """Distance of P_c from the reference path, and each V_i, over time."""
    from wmr_trajectory.geometry import distance_to_polyline
    plt = _plt()
    fig, (ae, av) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=False)
    for run in runs:
        ae.plot(run.t, distance_to_polyline(run.pc, run.path), lw=1,
                label=f'{run.trajectory}, {_scheme_label(run.scheme)}')
    ae.set_title(f'{runs[0].trajectory}: distance of P_c from the reference path')
    ae.set_ylabel('path error [m]')
    ae.set_xlabel('t [s]')
    ae.grid(alpha=0.3)
    ae.legend(fontsize=8)
    hybrid = next((r for r in runs if len(r.lyapunov) > 1), runs[0])
    # Modes that run the same controller have the same V_i at every step (Scheme 3's track,
    # approach and leave): one curve, its label naming every mode, rather than curves drawn
    # exactly over each other. Each curve its own line style, the first drawn on top.
    groups = identical_curves(hybrid.lyapunov)
    styles = ('-', '--', '-.', ':')
    for k, (modes, values) in enumerate(groups):
        label = ' = '.join(f'V.{m}' for m in modes) + (' (identical)' if len(modes) > 1 else '')
        av.semilogy(hybrid.t, np.maximum(values, 1e-12), lw=1.2 if k == 0 else 1.0,
                    ls=styles[k % len(styles)], zorder=3 + len(groups) - k, label=label)
    _draw_switches(av, hybrid)
    av.set_ylabel('V')
    av.set_xlabel('t [s]')
    av.set_title(f'Lyapunov functions, {hybrid.trajectory}, scheme {hybrid.scheme}'
                 + _switch_note(hybrid))
    av.grid(alpha=0.3)
    if hybrid.lyapunov:
        av.legend(fontsize=8)
    fig.tight_layout()
    return fig


def figure_motion(run: RunData):
    """v, omega, lateral acceleration v omega and angular acceleration d omega/dt against time,
    with the limits of ``run.limits`` (red dashed: +-max_speed, +-max_lateral_accel,
    +-max_angular_accel; omega has no limit of its own, |omega| <= max_lateral_accel / |v|)."""
    plt = _plt()
    limits = run.limits
    fig, axes = plt.subplots(4, 1, figsize=(11, 9), sharex=True, layout='constrained')
    av, aw, alat, aang = axes
    av.plot(run.t, run.v, lw=0.8, label='v')
    _draw_bound(av, limits and limits.max_speed, 'limit')
    av.set_ylabel('v [m/s]')
    aw.plot(run.t, run.omega, lw=0.8, label='omega')
    aw.set_ylabel('omega [rad/s]')
    alat.plot(run.t, run.v * run.omega, lw=0.8, label='v omega')
    _draw_bound(alat, limits and limits.max_lateral_accel, 'limit')
    alat.set_ylabel('lat. acc. [m/s²]')
    t1, alpha = angular_acceleration(run)
    aang.plot(t1, alpha, lw=0.8, label='d omega/dt')
    _draw_bound(aang, limits and limits.max_angular_accel, 'limit')
    aang.set_ylabel('ang. acc. [rad/s²]')
    aang.set_xlabel('t [s]')
    titles = ('forward speed v', 'angular velocity omega', 'lateral acceleration v omega',
              'angular acceleration d omega/dt')
    for ax, title in zip(axes, titles):
        _draw_switches(ax, run)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
        _legend_outside(ax)
    note = '' if limits is not None else ' (limits not known)'
    fig.suptitle(f'motion: {run.trajectory}, {_scheme_label(run.scheme)}{note}'
                 + ('; red dashed: limits' if limits is not None else '') + _switch_note(run),
                 fontsize=10)
    return fig


def figure_heading(run: RunData):
    """The heading of the robot and of the reference (unwrapped), and the heading error
    yaw - yaw_ref wrapped to [-pi, pi)."""
    plt = _plt()
    fig, (ah, ae) = plt.subplots(2, 1, figsize=(11, 5.5), sharex=True, layout='constrained')
    ah.plot(run.t, np.degrees(np.unwrap(run.yaw)), lw=0.9, label='robot yaw')
    if run.ref_yaw is not None:
        ah.plot(run.t, np.degrees(np.unwrap(run.ref_yaw)), 'k--', lw=0.8, label='reference yaw')
        ae.plot(run.t, np.degrees(_wrap(run.yaw - run.ref_yaw)), lw=0.8, label='yaw - yaw_ref')
        _legend_outside(ae)
    ae.set_title('heading error' + ('' if run.ref_yaw is not None else ' (reference heading not known)'),
                 fontsize=9)
    ah.set_title(f'heading: {run.trajectory}, {_scheme_label(run.scheme)}' + _switch_note(run),
                 fontsize=10)
    for ax in (ah, ae):
        _draw_switches(ax, run)
        ax.grid(alpha=0.3)
    _legend_outside(ah)
    ah.set_ylabel('heading [deg]')
    ae.set_ylabel('error [deg]')
    ae.set_xlabel('t [s]')
    return fig


def figure_torques(run: RunData):
    """The applied wheel torques, with +-``run.torque_bound`` if one was configured."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(11, 3.4), layout='constrained')
    ax.plot(run.t, run.tau[:, 0], lw=0.8, label='tau_r')
    ax.plot(run.t, run.tau[:, 1], lw=0.8, label='tau_l')
    _draw_bound(ax, run.torque_bound, 'torque bound')
    _draw_switches(ax, run)
    ax.set_xlabel('t [s]')
    ax.set_ylabel('torque [N m]')
    bound = (f'bound {run.torque_bound:g} N m' if run.torque_bound is not None
             else 'no torque bound configured')
    ax.set_title(f'wheel torques: {run.trajectory}, {_scheme_label(run.scheme)} ({bound})'
                 + _switch_note(run), fontsize=10)
    ax.grid(alpha=0.3)
    _legend_outside(ax)
    return fig


def write_figures(runs: Sequence[RunData], out_dir: str) -> list[str]:
    """Every figure for ``runs`` into ``out_dir``; returns the file names."""
    plt = _plt()
    os.makedirs(out_dir, exist_ok=True)
    names = []

    def save(fn, name, *args):
        fig = fn(*args)
        try:
            fig.savefig(os.path.join(out_dir, name), dpi=120, bbox_inches='tight')
        finally:
            plt.close(fig)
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
            save(figure_motion, f'motion_{trajectory}_scheme{run.scheme}.png', run)
            save(figure_heading, f'heading_{trajectory}_scheme{run.scheme}.png', run)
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
    lines = [f'# {title}', '', table, '', DEFINITIONS, '']
    if notes:
        lines += [notes, '']
    lines += [f'![{name}]({name})' for name in figures]
    path = os.path.join(out_dir, 'report.md')
    with open(path, 'w', encoding='utf-8') as f:
        f.write('\n'.join(lines) + '\n')
    return path
