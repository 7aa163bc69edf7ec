"""``compare`` (issue 11, point 5): bags, .mcap files and results.json side by side, each row
labelled with its input; a bad input reported and skipped, with a non-zero exit at the end."""
from __future__ import annotations

import json

from wmr_analysis import compare
from wmr_analysis.metrics import METRIC_KEYS


def results_file(path, *runs):
    rows = []
    for trajectory, scheme, time_s in runs:
        row = dict.fromkeys(METRIC_KEYS, 0.0)
        row.update(trajectory=trajectory, scheme=scheme, completed=True, completion_time_s=time_s,
                   switch_count=0, mlf_condition_held=True)
        rows.append(row)
    path.write_text(json.dumps({'runs': rows}))
    return path


def test_results_files_side_by_side_labelled_by_input(tmp_path, capsys):
    a = results_file(tmp_path / 'a.json', ('dense', 1, 35.78), ('sparse', '2', 162.35))
    b = results_file(tmp_path / 'b.json', ('dense', '3', 30.5))
    assert compare.main([str(a), str(b)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert any('dense' in line and '1 (#1)' in line and '35.78' in line for line in lines), out
    assert any('sparse' in line and '2 (#1)' in line and '162.35' in line for line in lines), out
    assert any('dense' in line and '3 (#2)' in line and '30.50' in line for line in lines), out
    assert f'#1: {a}' in out and f'#2: {b}' in out


def test_a_bad_input_is_reported_and_skipped(tmp_path, capsys):
    good = results_file(tmp_path / 'good.json', ('dense', '2', 26.84))
    (tmp_path / 'broken.json').write_text('{"runs": [')
    (tmp_path / 'empty.json').write_text('{"other": 1}')
    (tmp_path / 'text.mcap').write_text('not a bag')
    inputs = [tmp_path / 'broken.json', good, tmp_path / 'empty.json', tmp_path / 'text.mcap',
              tmp_path / 'missing']
    assert compare.main([str(p) for p in inputs]) == 1
    captured = capsys.readouterr()
    assert '2 (#2)' in captured.out and '26.84' in captured.out
    errors = captured.err.splitlines()
    assert len(errors) == 5 and 'Traceback' not in captured.err  # four inputs, then the count
    assert 'not valid JSON' in errors[0] and 'no "runs" list' in errors[1]
    assert 'not an MCAP file' in errors[2] and 'recovery' not in errors[2]
    assert errors[-1] == 'compare: 4 of 5 inputs could not be read'


def test_no_readable_input_exits_2(tmp_path, capsys):
    (tmp_path / 'x.json').write_text('[]')
    assert compare.main([str(tmp_path / 'x.json')]) == 2
    assert capsys.readouterr().out == ''
