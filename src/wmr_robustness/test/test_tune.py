"""scripts/tune.sh (wmr_robustness.tune) on a short polyline: a small search ends with a best.yaml
that the offline runner takes and that is no worse than the defaults on both objectives, each
figure recomputed here from the batch runner's runs; a bad space is one line and status 2; Ctrl-C
keeps the finished trials and --resume finishes the search."""
import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from wmr_scenario.perturbation import Perturbation
from wmr_scenario.scenario import load_scenario
from wmr_robustness.batch import BatchRunner
from wmr_robustness.study import load_study

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(Path(__file__).parent))
from test_monte_carlo import small_config  # noqa: E402  # the same short study, after the path

SAMPLES = 4
SPACE = {'parameters': {'supervisor.corner_rate': [0.5, 1.0],
                        'heading_controller.kp[1]': [10.0, 60.0],
                        'heading_controller.kd[1]': [5.0, 20.0]}}
# the defaults of these three in config/supervisor_3.yaml and config/controllers.yaml
DEFAULTS = {'supervisor.corner_rate': 0.75, 'heading_controller.kp[1]': 25.0,
            'heading_controller.kd[1]': 10.0}


def tune(args, **kwargs):
    return subprocess.run([sys.executable, '-m', 'wmr_robustness.tune', *map(str, args)],
                          capture_output=True, text=True, timeout=600, **kwargs)


def write_space(path: Path, space) -> Path:
    path.write_text(yaml.safe_dump(space))
    return path


def search_args(config: Path, space: Path, out: Path, trials: int):
    return ['--study', config / 'studies' / 'small.yaml', '--scheme', '3', '--space', space,
            '--trials', trials, '--samples', SAMPLES, '--out', out, '--config', config,
            '--workers', 1]


def scores(cfg, study) -> tuple[float, float, float]:
    """The two objectives and the limit ratio of ``cfg``, from its runs here: p95 of the
    completion time (a failed run's simulated time) and of the worst overshoot over samples
    0 .. SAMPLES-1; the p99 over those runs of the largest figure / limit."""
    runs = BatchRunner(cfg, study.samples_of(0, SAMPLES)).run().metrics
    times = [m['completion_time_s'] if m['completed'] else m['simulated_time_s'] for m in runs]
    limits = cfg.limits
    ratios = [max(m['max_speed_mps'] / limits.max_speed,
                  m['max_lateral_accel_mps2'] / limits.max_lateral_accel,
                  m['max_angular_accel_radps2'] / limits.max_angular_accel) for m in runs]
    return (float(np.percentile(times, 95)),
            float(np.percentile([m['max_corner_overshoot_m'] for m in runs], 95)),
            float(np.percentile(ratios, 99)))


def test_a_small_search_ends_with_a_best_no_worse_than_the_defaults(tmp_path):
    config = small_config(tmp_path)
    out = tmp_path / 'tune'
    result = tune(search_args(config, write_space(tmp_path / 'space.yaml', SPACE), out, 10))
    assert result.returncode == 0, result.stderr
    assert 'Traceback' not in result.stderr
    assert '10/10 trials' in result.stderr and 's left' in result.stderr
    with open(out / 'trials.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 10
    defaults = [r for r in rows if r['default'] == 'true']
    assert len(defaults) == 1
    assert {k: float(defaults[0][k]) for k in DEFAULTS} == DEFAULTS
    for row in rows:
        for key, (low, high) in SPACE['parameters'].items():
            assert low <= float(row[key]) <= high
    assert (out / 'front.png').stat().st_size > 1000
    # best.yaml in the offline runner's loader; its figures and the defaults', recomputed
    study = load_study(str(config / 'studies' / 'small.yaml'))
    best_cfg = load_scenario('polyline', '3', str(config), [str(out / 'best.yaml')])
    default_cfg = load_scenario('polyline', '3', str(config))
    best, default = scores(best_cfg, study), scores(default_cfg, study)
    best_row = next(r for r in rows if r['best'] == 'true')
    for got, row in ((best, best_row), (default, defaults[0])):
        assert got == (float(row['completion_p95_s']), float(row['overshoot_p95_m']),
                       float(row['limit_ratio_p99']))
    assert best[0] <= default[0] and best[1] <= default[1]
    assert best[2] <= default[2] * 1.01  # no worse on the limits, to the 1 % slack
    nominal = BatchRunner(best_cfg, [Perturbation()]).run().metrics[0]
    assert float(best_row['nominal_completion_s']) == nominal['completion_time_s']


@pytest.mark.parametrize('entry,words', [
    ({'heading_controller.kq[1]': [1.0, 2.0]}, 'kq is not a parameter'),
    ({'plant.mass': [1.0, 2.0]}, 'plant is not a node the scheme tunes'),
    ({'heading_controller.kp[1]': [25.0, 25.0]}, 'is empty'),
    ({'heading_controller.kp[1]': [30.0, 20.0]}, 'is empty'),
    ({'heading_controller.kp': [10.0, 20.0]}, 'name one element'),
    ({'heading_controller.kp[1]': {'range': [0.0, 2.0], 'log': True}}, 'above 0'),
    ({'supervisor.corner_rate': [0.5, 1.5]}, '1.5 is refused'),
    ({'heading_controller.kp[1]': 'wide'}, 'two numbers'),
])
def test_a_bad_space_is_one_line_and_status_2(tmp_path, entry, words):
    config = small_config(tmp_path)
    out = tmp_path / 'tune'
    result = tune(search_args(config, write_space(tmp_path / 'space.yaml', {'parameters': entry}),
                              out, 4))
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert result.stderr.startswith('tune: error: space') and words in result.stderr
    assert not out.exists()


@pytest.mark.parametrize('content,words', [
    (bytes(range(128, 256)), 'not a text file (byte 0 is not UTF-8)'),
    (b'parameters: [\n', 'not valid YAML'),
    (b'', 'expected one key, parameters'),
])
def test_a_space_file_that_is_binary_not_yaml_or_empty_is_one_line_and_status_2(tmp_path, content,
                                                                                 words):
    config = small_config(tmp_path)
    space = tmp_path / 'space.yaml'
    space.write_bytes(content)
    out = tmp_path / 'tune'
    result = tune(search_args(config, space, out, 4))
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip() == result.stderr.strip().splitlines()[0], result.stderr
    assert result.stderr.startswith(f'tune: error: space {space}: ') and words in result.stderr
    assert not out.exists()


def test_a_corner_rate_on_a_scheme_without_one_is_refused(tmp_path):
    config = small_config(tmp_path)
    args = search_args(config, write_space(tmp_path / 'space.yaml', SPACE), tmp_path / 'x', 4)
    args[args.index('--scheme') + 1] = '1'
    result = tune(args)
    assert result.returncode == 2 and 'has no corner_rate reset' in result.stderr, result.stderr


def test_ctrl_c_keeps_the_finished_trials_and_resume_finishes_the_search(tmp_path):
    config = small_config(tmp_path)
    out = tmp_path / 'tune'
    log = tmp_path / 'tune.log'
    with open(log, 'w') as stderr:
        proc = subprocess.Popen([sys.executable, '-m', 'wmr_robustness.tune',
                                 *map(str, search_args(config, write_space(tmp_path / 's.yaml',
                                                                           SPACE), out, 40))],
                                stdout=subprocess.PIPE, stderr=stderr, text=True,
                                start_new_session=True)
    deadline = time.monotonic() + 300
    while log.read_text().count(' trials, ') < 3:
        assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)
    proc.communicate(timeout=120)
    text = log.read_text()
    assert proc.returncode == 130, text
    assert 'Traceback' not in text
    last = text.strip().splitlines()[-1]
    assert last.startswith('[tune] interrupted (SIGINT)') and f'--resume {out}' in last, last
    with open(out / 'trials.csv', newline='') as f:
        kept = list(csv.DictReader(f))
    assert 3 <= len(kept) < 40
    again = tune(['--resume', out, '--trials', 12, '--workers', 1])
    assert again.returncode == 0, again.stderr
    with open(out / 'trials.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 12 and sum(r['default'] == 'true' for r in rows) == 1
    assert [r['trial'] for r in kept] == [r['trial'] for r in rows][:len(kept)]


def test_resume_refuses_the_search_arguments(tmp_path):
    result = tune(['--resume', tmp_path, '--scheme', '3'])
    assert result.returncode == 2 and 'not with --scheme' in result.stderr, result.stderr
