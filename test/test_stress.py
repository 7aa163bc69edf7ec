"""``scripts/stress.sh`` (``wmr_bringup.stress``): bad arguments, one real-time run under load
whose report adds up against its run.json, and Ctrl-C in the middle of a run."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenario_process import domain_id, ros_env  # noqa: E402

from wmr_bringup.record import topic_rows  # noqa: E402

STRESS = [sys.executable, '-m', 'wmr_bringup.stress']
PLANT_TOPICS = ('/clock', '/odom', '/wheel_states')


def test_bad_arguments_are_one_line_and_status_2(tmp_path):
    full = tmp_path / 'full'
    full.mkdir()
    (full / 'x').write_text('x')
    for args, says in ((['--rat', '500'], 'unrecognized arguments: --rat'),
                       (['--rate', '300'], 'not a whole number of 0.5 ms substeps'),
                       (['--runs', '0'], '--runs must be a whole number >= 1'),
                       (['--hogs', 'two'], '--hogs must be'),
                       (['--layout', 'both'], "invalid choice: 'both'"),
                       (['--out', str(full)], 'is not an empty directory')):
        done = subprocess.run(STRESS + args, capture_output=True, text=True, timeout=60)
        assert done.returncode == 2, (args, done.stderr)
        assert done.stdout == '' and done.stderr.count('\n') == 1, (args, done.stderr)
        assert done.stderr.startswith('stress: error: ') and says in done.stderr, done.stderr
    assert os.listdir(full) == ['x']


def test_one_run_under_load_reports_what_its_run_json_says(tmp_path):
    out = tmp_path / 'runs'
    done = subprocess.run(STRESS + ['--runs', '1', '--hogs', '1', '--out', str(out)],
                          capture_output=True, text=True, timeout=900,
                          env=ros_env(domain_id()))
    assert done.returncode in (0, 1), done.stdout + done.stderr
    with open(out / 'composed-000' / 'run.json', encoding='utf-8') as f:
        record = json.load(f)
    assert record['realtime_factor'] == 1.0
    rows = {t: record['topics'][t] for t in PLANT_TOPICS}
    lost_any = False
    for topic, row in rows.items():
        assert row['recorded'] > 100 and row['lost'] is not None and row['lost'] >= 0
        if row['published'] is None:  # the loop's process killed at its stop: no plant report
            lost_any = True           # the end of the run cannot be counted: not 'nothing lost'
            assert f"{topic} ?/{row['recorded']}/{row['lost']}" in done.stdout
            continue
        assert row['gap'] == row['published'] - row['recorded']      # the counts add up
        if row['gap'] or row['lost']:
            lost_any = True
            assert row['reason'] and 'not known' not in row['reason'], row
        else:
            assert row['reason'] == ''
        # the line of the run says the same numbers
        assert f"{topic} {row['published']}/{row['recorded']}/{row['lost']}" in done.stdout
    assert done.returncode == (1 if lost_any else 0), done.stdout
    # the load is gone: no page-cache file left beside the runs
    assert not (out / 'stress-io.bin').exists()
    assert re.search(r'\[stress\] composed: 1 runs, \d+ with messages lost', done.stdout)


def test_ctrl_c_stops_the_current_run_and_says_what_was_done(tmp_path):
    out = tmp_path / 'runs'
    process = subprocess.Popen(STRESS + ['--runs', '3', '--hogs', '1', '--out', str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=ros_env(domain_id()), start_new_session=True)
    deadline = time.monotonic() + 300
    run_json = out / 'composed-000' / 'run.json'
    while not run_json.exists():  # written once every process of the run has started
        assert time.monotonic() < deadline and process.poll() is None
        time.sleep(0.2)
    time.sleep(2.0)
    os.killpg(process.pid, signal.SIGINT)  # a terminal's Ctrl-C: the whole process group
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stdout + stderr
    assert 'Traceback' not in stderr
    assert '[stress] interrupted: 1 run(s) done (the last one stopped)' in stderr
    assert '[stress] composed run 1/3: exit 130' in stdout
    with open(run_json, encoding='utf-8') as f:
        assert json.load(f)['state'] == 'ended'    # the bring-up stopped its graph in order
    assert not (out / 'composed-001').exists()
    assert not (out / 'stress-io.bin').exists()


def test_run_json_rows_add_up_and_say_why():
    losses = {'/odom': {'depth': 1000, 'recorded': 90, 'lost_dds': 2, 'skipped': 5,
                        'before_first': 3, 'unwritten': 0, 'reason': 'R'},
              '/clock': {'depth': 1000, 'recorded': 100, 'lost_dds': 0, 'skipped': 0,
                         'before_first': 0, 'unwritten': 0, 'reason': ''}}
    rows = topic_rows({'/odom': 100, '/clock': 100, '/wheel_states': 100},
                      {'/odom': 90, '/clock': 100}, losses)
    assert rows['/clock'] == {'published': 100, 'recorded': 100, 'lost': 0, 'skipped': 0,
                              'gap': 0, 'reason': ''}
    odom = rows['/odom']
    assert odom['gap'] == 10 and odom['lost'] == 2 and odom['skipped'] == 5
    # 10 = 5 skipped + 3 before the first + 2 after the last
    assert odom['reason'] == ('R; 3 published before the recorder received its first; '
                              '2 published after the last one the recorder received')
    assert rows['/wheel_states']['recorded'] == 0 and rows['/wheel_states']['gap'] == 100
    assert rows['/wheel_states']['reason'] == 'not known (no loss counts from the recorder)'
    failed = topic_rows({'/odom': 100}, {'/odom': 90}, None, 'disk full')['/odom']
    assert failed['lost'] is None and failed['reason'] == 'disk full'
