"""The experiments' list of schemes and the Pareto front's arithmetic (wmr_analysis.pareto), on
hand-made inputs: the target line is the issue's own example, the skipped scheme a missing file."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from wmr_analysis.pareto import experiment_schemes, line_value, load_experiment, main, targets
from wmr_common.params import ConfigError

CONFIG = Path(__file__).resolve().parents[3] / 'config'
S1, S2 = (35.78, 0.020), (26.84, 0.675)   # dense, Scheme 1 and Scheme 2 (docs/results.md)


def test_the_line_through_scheme_1_and_2_gives_the_issues_examples():
    """Issue 12: 'a dense run at 30 s must overshoot at most about 0.22 m; at 32 s about 0.15 m'."""
    assert 0.5 * line_value(S1, S2, 30.0) == pytest.approx(0.22, abs=0.005)
    assert 0.5 * line_value(S1, S2, 32.0) == pytest.approx(0.15, abs=0.005)
    assert line_value(S1, S2, S1[0]) == pytest.approx(S1[1])
    assert line_value(S1, S2, S2[0]) == pytest.approx(S2[1])


def row(scheme, time, overshoot, family='main', label=None, kept=True, mlf=True):
    return {'trajectory': 'dense', 'scheme': scheme, 'label': label or scheme, 'family': family,
            'completed': True, 'time': time, 'overshoot': overshoot, 'limits_kept': kept,
            'mlf_held': mlf, 'corner_rate': None}


def test_targets_judge_each_run_of_the_scheme_against_half_the_line():
    rows = [row('1', *S1), row('2', *S2),
            row('3', 30.0, 0.20, label='a'),                  # under 0.2218: met
            row('3', 30.0, 0.12, 'sweep', label='f'),         # met, and under 0.675 / 5 = 0.135
            row('3', 30.0, 0.23, 'sweep', label='b'),         # over: not met
            row('3', 30.0, 0.10, 'sweep', label='c', kept=False),  # a limit broken: not met
            row('3', 36.0, 0.001, 'sweep', label='d'),        # under 0.0020: met, slower than S1
            row('3', 25.0, 0.9, 'unlimited_turn', label='e')]  # a variant: not judged
    goals = {g['label']: g for g in targets(rows, '3')}
    assert sorted(goals) == ['a', 'b', 'c', 'd', 'f']
    assert goals['a']['half_line'] == pytest.approx(0.2218, abs=1e-3)
    assert [goals[k]['target_met'] for k in 'abcdf'] == [True, False, False, True, True]
    # the stretch: faster than Scheme 1 and under a fifth of Scheme 2's overshoot
    assert [goals[k]['stretch_met'] for k in 'adf'] == [False, False, True]


def test_the_listed_schemes_without_a_file_are_skipped_with_one_line(tmp_path, capsys):
    config = tmp_path / 'config'
    shutil.copytree(CONFIG, config)
    present, missing = experiment_schemes(str(config))
    assert present == [s for s in ['1', '2', '3', 'nav2_peer']
                       if (config / f'supervisor_{s}.yaml').exists()]
    (config / 'supervisor_3.yaml').unlink()
    present, missing = experiment_schemes(str(config))
    assert '3' in missing and '3' not in present
    assert main(['schemes', '--config', str(config)]) == 0
    out, err = capsys.readouterr()
    assert out.split() == present
    assert '[experiment] skipping scheme 3: no config/supervisor_3.yaml yet' in err.splitlines()
    (config / 'experiment.yaml').write_text('experiment:\n  schemes: [1, 2]\n')
    with pytest.raises(ConfigError, match='experiment.schemes'):
        load_experiment(str(config))
    assert main(['schemes', '--config', str(config)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_the_sweep_is_read_from_the_experiment_file():
    experiment = load_experiment(str(CONFIG))
    assert experiment['schemes'][:3] == ['1', '2', '3']
    assert experiment['pareto_scheme'] == '3' and experiment['pareto_edge'] == 'slow'
    assert all(0.0 < r <= 1.0 for r in experiment['corner_rates'])


def test_without_the_swept_schemes_file_the_sweep_is_skipped_with_one_line(tmp_path, capsys):
    from wmr_analysis.pareto import sweep
    config = tmp_path / 'config'
    shutil.copytree(CONFIG, config)
    (config / 'supervisor_3.yaml').unlink()
    assert sweep(str(config), str(tmp_path / 'out')) == []
    assert capsys.readouterr().out.splitlines() == [
        '[pareto] skipping the sweep: no config/supervisor_3.yaml']
    assert (tmp_path / 'out' / 'pareto_sweep.json').exists()


def test_the_front_labels_overlap_nothing_and_the_legend_draws_the_sweep_filled(tmp_path):
    """Scheme 3 at r = 1 (24.00 s, 0.205 m) and the Nav2 peer (24.61 s, 0.198 m) lie within a label's
    width of each other on the dense staircase (docs/results.md): their labels must not cover
    each other nor the legend; the legend's sweep marker is filled, as the sweep's points are."""
    from wmr_analysis.pareto import plot
    points = [('2', '2', 'main', 26.84, 0.675), ('1', '1', 'main', 35.78, 0.020),
              ('3', '3 (r = 0.75)', 'main', 26.98, 0.118), ('3', '3 (r = 1)', 'sweep', 24.00, 0.205),
              ('3', '3 (r = 0.5)', 'sweep', 30.17, 0.074), ('nav2_peer', 'nav2_peer', 'main', 24.61, 0.198),
              ('2', '2', 'paper_controllers', 27.3, 0.70)]
    rows = [dict(trajectory=t, scheme=s, label=label, family=f, completed=True, time=x, overshoot=y,
                 limits_kept=True, mlf_held=True, corner_rate=None)
            for t in ('sparse', 'dense') for s, label, f, x, y in points]
    fig = plot(rows, str(tmp_path / 'pareto.png'), '3')
    assert (tmp_path / 'pareto.png').stat().st_size > 10_000
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    renderer = FigureCanvasAgg(fig).get_renderer()  # the closed figure's extents, as saved
    for ax in fig.axes:
        notes = [c for c in ax.texts]
        assert sorted(n.get_text() for n in notes) == sorted(p[1] for p in points if p[2] != 'paper_controllers')
        boxes = [n.get_window_extent(renderer) for n in notes]
        legend = ax.get_legend().get_window_extent(renderer)
        for i, box in enumerate(boxes):
            assert not box.overlaps(legend), notes[i].get_text()
            for j in range(i):
                assert not box.overlaps(boxes[j]), (notes[i].get_text(), notes[j].get_text())
        handles = dict(zip(*reversed(ax.get_legend_handles_labels())))
        assert handles['sweep'].get_markerfacecolor() == handles['sweep'].get_color()  # filled
        assert handles['paper_controllers'].get_markerfacecolor() == 'none'            # hollow
