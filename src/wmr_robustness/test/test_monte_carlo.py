"""scripts/monte_carlo.sh against a cluster of separate processes on localhost -- a ``dask
scheduler`` and two ``dask worker`` -- and again on a LocalCluster: the same files bit for bit,
one row per run whose inputs are the study's samples, and a summary that counts what the rows say.
A small study on a short polyline keeps it fast."""
import csv
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from wmr_analysis.perturbation import FIELDS
from wmr_robustness.study import load_study

ROOT = Path(__file__).resolve().parents[3]
CONFIG = ROOT / 'config'
SCRIPT = ROOT / 'scripts' / 'monte_carlo.sh'
BIN = Path(sys.executable).parent


def small_config(tmp: Path) -> Path:
    config = tmp / 'config'
    shutil.copytree(CONFIG, config)
    traj = yaml.safe_load((config / 'trajectory.yaml').read_text())
    traj['/**/trajectory_generator']['ros__parameters']['polyline']['waypoints'] = [
        0.0, 0.0, 0.6, 0.0, 0.6, 0.4]
    (config / 'trajectory.yaml').write_text(yaml.safe_dump(traj))
    study = yaml.safe_load((config / 'studies' / 'robustness.yaml').read_text())
    study.update(trajectories=['polyline'], samples=4, batch_size=2)
    (config / 'studies' / 'small.yaml').write_text(yaml.safe_dump(study))
    return config


def start(args, log: Path):
    return subprocess.Popen(args, stdout=log.open('w'), stderr=subprocess.STDOUT,
                            start_new_session=True)


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two single-threaded workers, each its own process; the address."""
    info = tmp_path / 'scheduler.json'
    procs = [start([str(BIN / 'dask'), 'scheduler', '--host', '127.0.0.1', '--port', '0',
                    '--no-dashboard', '--scheduler-file', str(info)], tmp_path / 'scheduler.log')]
    try:
        deadline = time.monotonic() + 60
        while not info.exists() or not info.read_text().strip():
            assert time.monotonic() < deadline, (tmp_path / 'scheduler.log').read_text()
            time.sleep(0.2)
        time.sleep(0.2)
        address = json.loads(info.read_text())['address']
        for i in range(2):
            procs.append(start([str(BIN / 'dask'), 'worker', address, '--nthreads', '1',
                                '--nworkers', '1', '--no-dashboard', '--name', f'w{i}'],
                               tmp_path / f'worker{i}.log'))
        from distributed import Client
        with Client(address, timeout='30s') as client:
            client.wait_for_workers(2, timeout=120)
        yield address, procs[1:]
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def run(args, env_root: Path):
    env = dict(os.environ, WMR_ROOT=str(ROOT))
    return subprocess.run([str(SCRIPT)] + args, capture_output=True, text=True, timeout=600,
                          env=env)


def test_a_study_on_a_scheduler_and_two_workers_and_again_on_a_local_cluster(tmp_path, cluster):
    cluster, _ = cluster
    config = small_config(tmp_path)
    study_file = config / 'studies' / 'small.yaml'
    first = run(['--study', str(study_file), '--out', str(tmp_path / 'a'), '--config', str(config),
                 '--scheduler', cluster], ROOT)
    assert first.returncode == 0, first.stderr
    # the study's four schemes on 4 samples; Scheme 3 and the Nav2 peer by the scalar runner
    assert 'on 2 worker(s)' in first.stderr and '16/16 runs' in first.stderr
    assert first.stderr.count('its runs go through the scalar offline runner') == 2, first.stderr
    assert 'left' in first.stderr  # the progress line: runs done and the time left
    again = run(['--study', str(study_file), '--out', str(tmp_path / 'b'), '--config', str(config),
                 '--workers', '1'], ROOT)
    assert again.returncode == 0, again.stderr
    for name in ('runs.csv', 'summary.json'):
        assert (tmp_path / 'a' / name).read_bytes() == (tmp_path / 'b' / name).read_bytes(), name
    for name in ('distributions.png', 'overshoot_drivers.png'):
        assert (tmp_path / 'a' / name).stat().st_size > 1000

    study = load_study(str(study_file))
    with open(tmp_path / 'a' / 'runs.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert [(r['scheme'], int(r['sample'])) for r in rows] == [
        (s, i) for s in ('1', '2', '3', 'nav2_peer') for i in range(4)]
    for row in rows:  # the inputs of each row are the study's sample
        p = study.sample(int(row['sample']))
        for name in FIELDS:
            assert float(row[name]) == getattr(p, name), name
    summary = json.loads((tmp_path / 'a' / 'summary.json').read_text())
    assert summary['study']['samples'] == 4 and summary['study']['seed'] == study.seed
    for entry in summary['results']:
        mine = [r for r in rows if r['scheme'] == entry['scheme']]
        assert entry['runs'] == 4
        assert entry['completed'] == sum(r['completed'] == 'true' for r in mine)
        worst = max(float(r['max_corner_overshoot_m']) for r in mine)
        assert entry['worst_overshoot_m']['max'] == worst
        assert entry['mlf_violations']['switches'] == sum(int(r['mlf_violations']) for r in mine)
    assert '| polyline | 1 | 4 |' in first.stdout


def test_the_batches_of_a_worker_killed_mid_study_are_run_on_the_other(tmp_path, cluster):
    """One batch per run: once the first has come back, the first worker (its nanny and its
    process) is killed; the study completes on the other, with the rows the batch runner gives
    in this process."""
    import signal
    from wmr_analysis.scenario import load_scenario
    from wmr_robustness.monte_carlo import run_batch
    address, workers = cluster
    config = small_config(tmp_path)
    study_file = config / 'studies' / 'small.yaml'
    data = yaml.safe_load(study_file.read_text())
    data.update(batch_size=1, schemes=['1'])
    study_file.write_text(yaml.safe_dump(data))
    proc = subprocess.Popen([str(SCRIPT), '--study', str(study_file), '--out', str(tmp_path / 'k'),
                             '--config', str(config), '--scheduler', address],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, WMR_ROOT=str(ROOT)))
    lines = []
    for line in proc.stderr:
        lines.append(line)
        if '1/4 runs' in line:
            os.killpg(workers[0].pid, signal.SIGKILL)
            break
    rest, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, ''.join(lines) + err
    assert workers[0].poll() is not None  # it was killed while the study ran
    study = load_study(str(study_file))
    cfg = load_scenario('polyline', '1', str(config))
    with open(tmp_path / 'k' / 'runs.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert [int(r['sample']) for r in rows] == [0, 1, 2, 3]
    for row in rows:
        i = int(row['sample'])
        expected = run_batch(cfg, study, i, i + 1)[0]
        assert float(row['max_corner_overshoot_m']) == expected['max_corner_overshoot_m']
        assert float(row['rms_path_error_m']) == expected['rms_path_error_m']


def test_an_unreachable_scheduler_is_one_line_and_status_2(tmp_path):
    config = small_config(tmp_path)
    result = run(['--study', str(config / 'studies' / 'small.yaml'), '--out', str(tmp_path / 'o'),
                  '--config', str(config), '--scheduler', 'tcp://127.0.0.1:9'], ROOT)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].startswith('monte_carlo: error: cannot reach')


def test_a_scheme_the_compiled_runner_cannot_run_goes_through_the_scalar_runner(tmp_path):
    """Scheme 3 (its guards read the corner signals) and the Nav2 peer (a kind without a compiled
    implementation): a task's rows are the scalar offline runner's figures of each sample -- the
    runner the compiled one is checked against -- on the perturbed plant of that sample."""
    from wmr_analysis.metrics import compute_metrics
    from wmr_analysis.offline_runner import simulate
    from wmr_analysis.scenario import load_scenario
    from wmr_robustness.batch import unsupported
    from wmr_robustness.monte_carlo import FIGURES, run_batch
    config = small_config(tmp_path)
    study = load_study(str(config / 'studies' / 'small.yaml'))
    for scheme in ('3', 'nav2_peer'):
        cfg = load_scenario('polyline', scheme, str(config))
        assert unsupported(cfg) is not None
        rows = run_batch(cfg, study, 1, 3)
        assert [r['sample'] for r in rows] == [1, 2] and {r['scheme'] for r in rows} == {scheme}
        for row, p in zip(rows, study.samples_of(1, 3)):
            data = simulate(cfg, perturbation=p).data
            expected = compute_metrics(data, cfg.scenario.goal_tolerance, cfg.scenario.corner_window)
            shared = [k for k in FIGURES if k in expected]
            assert {k: row[k] for k in shared} == {k: expected[k] for k in shared}, scheme
            assert row['mlf_violations'] == [t['mlf_held'] for t in data.transitions].count(False)
            assert row['simulated_time_s'] == data.t[-1]
            assert {k: row[k] for k in p.values()} == p.values()


def test_the_two_paths_give_the_same_rows_for_a_scheme_both_can_run(tmp_path):
    """Scheme 1 by the compiled runner and by the scalar path of a task: the same figures (the
    RMS path error to 1e-12: its mean is summed in another order), so a table mixing both paths
    compares like with like."""
    from wmr_analysis.scenario import load_scenario
    from wmr_robustness.monte_carlo import FIGURES, run_batch, scalar_figures
    config = small_config(tmp_path)
    study = load_study(str(config / 'studies' / 'small.yaml'))
    cfg = load_scenario('polyline', '1', str(config))
    rows = run_batch(cfg, study, 0, 3)
    for row, p in zip(rows, study.samples_of(0, 3)):
        scalar = scalar_figures(cfg, p)
        assert row['rms_path_error_m'] == pytest.approx(scalar['rms_path_error_m'], rel=1e-12)
        others = [k for k in FIGURES if k != 'rms_path_error_m']
        assert {k: row[k] for k in others} == {k: scalar[k] for k in others}


def test_the_time_left_weighs_a_scalar_run_as_a_hundred_compiled_ones(monkeypatch):
    """100 compiled runs done in 10 s (0.1 s each), 4 scalar runs of 100 times the cost to go:
    40 s left, not the 0.4 s an estimate by the count of runs would promise."""
    import io
    from wmr_robustness import monte_carlo
    clock = iter([0.0, 10.0])
    monkeypatch.setattr(monte_carlo.time, 'perf_counter', lambda: next(clock))
    stream = io.StringIO()
    progress = monte_carlo.Progress(104, stream=stream, work=100 + 4 * monte_carlo.SCALAR_COST)
    progress.update(100, 100)
    assert stream.getvalue().strip().endswith('100/104 runs, 10 s elapsed, 40 s left')
