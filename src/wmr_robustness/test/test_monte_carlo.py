"""scripts/monte_carlo.sh against a cluster of separate processes on localhost -- a ``dask
scheduler`` and two ``dask worker`` -- and again on a LocalCluster: the same files bit for bit,
one row per run whose inputs are the study's samples, and a summary that counts what the rows say.
A small study on a short polyline keeps it fast."""
import csv
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from wmr_scenario.perturbation import FIELDS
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
    # the study's four schemes on 4 samples, every one compiled
    assert 'on 2 worker(s)' in first.stderr and '16/16 runs' in first.stderr
    assert 'its runs go through the scalar offline runner' not in first.stderr, first.stderr
    assert 'left' in first.stderr  # the progress line: runs done and the time left
    # twice at once on local clusters (two terminals): neither meets the other, nor warns
    env = dict(os.environ, WMR_ROOT=str(ROOT))
    twice = [subprocess.Popen([str(SCRIPT), '--study', str(study_file), '--out', str(tmp_path / out),
                               '--config', str(config), '--workers', '1'], env=env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE) for out in 'bc']
    for proc in twice:
        _, stderr = proc.communicate(timeout=600)
        assert proc.returncode == 0, stderr
        assert 'Warning' not in stderr and 'already in use' not in stderr, stderr
    for out in 'bc':
        for name in ('runs.csv', 'summary.json'):
            assert (tmp_path / 'a' / name).read_bytes() == (tmp_path / out / name).read_bytes(), name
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
    from wmr_scenario.scenario import load_scenario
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


def test_a_scenario_the_compiled_runner_cannot_run_goes_through_the_scalar_runner(tmp_path):
    """A figure eight (a trajectory without a compiled sampler; a quarter of a lap of small lobes)
    under Schemes 1 and the Nav2 peer: a task's rows are the scalar offline runner's figures of
    each sample -- the runner the compiled one is checked against -- on the perturbed plant of
    that sample."""
    from wmr_analysis.metrics import compute_metrics
    from wmr_scenario.offline_runner import simulate
    from wmr_scenario.scenario import load_scenario
    from wmr_robustness.batch import unsupported
    from wmr_robustness.monte_carlo import FIGURES, run_batch
    config = small_config(tmp_path)
    traj = yaml.safe_load((config / 'trajectory.yaml').read_text())
    traj['/**/trajectory_generator']['ros__parameters']['figure_eight'] = {'radius': 0.4,
                                                                         'laps': 0.25}
    (config / 'trajectory.yaml').write_text(yaml.safe_dump(traj))
    study = load_study(str(config / 'studies' / 'small.yaml'))
    for scheme in ('3', 'nav2_peer'):
        assert unsupported(load_scenario('polyline', scheme, str(config))) is None
    for scheme in ('1', 'nav2_peer'):
        cfg = load_scenario('figure_eight', scheme, str(config))
        assert 'has no compiled sampler' in unsupported(cfg)
        rows = run_batch(cfg, study, 1, 3)
        assert [r['sample'] for r in rows] == [1, 2] and {r['scheme'] for r in rows} == {scheme}
        for row, p in zip(rows, study.samples_of(1, 3)):
            data = simulate(cfg, perturbation=p).data
            expected = compute_metrics(data, cfg.scenario)
            shared = [k for k in FIGURES if k in expected]
            assert {k: row[k] for k in shared} == {k: expected[k] for k in shared}, scheme
            assert row['mlf_violations'] == [t['mlf_held'] for t in data.transitions].count(False)
            assert row['simulated_time_s'] == data.t[-1]
            assert {k: row[k] for k in p.values()} == p.values()


def test_the_two_paths_give_the_same_rows_for_a_scheme_both_can_run(tmp_path):
    """Scheme 1 by the compiled runner and by the scalar path of a task: the same figures (the
    RMS path error to 1e-12: its mean is summed in another order), so a table mixing both paths
    compares like with like."""
    from wmr_scenario.scenario import load_scenario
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


def test_the_time_left_is_measured_on_warm_tasks_and_estimating_before(monkeypatch):
    """Two workers; 100 compiled and 4 scalar runs. The first task of each worker (10 runs in
    30 s: the kernel's compilation) says "estimating"; a warm task of 10 runs in 1 s gives 0.1 s
    a compiled run, and the scalar runs, not measured yet, cost SCALAR_COST times that: (80 x 0.1
    + 4 x 0.1 x 100) / 2 workers = 24 s left -- not the 30 s x 9 the first task alone would
    extrapolate to."""
    import io
    from wmr_robustness import monte_carlo
    clock = iter([0.0, 30.0, 31.0, 40.0])
    monkeypatch.setattr(monte_carlo.time, 'perf_counter', lambda: next(clock))
    stream = io.StringIO()
    progress = monte_carlo.Progress(104, 2, {False: 100, True: 4}, stream=stream)
    progress.update(10, False, 30.0, warm=False)
    assert stream.getvalue().splitlines()[-1].endswith(
        '10/104 runs, 30 s elapsed, time left: estimating')
    progress.update(10, False, 1.0, warm=True)
    assert monte_carlo.SCALAR_COST == 100
    assert stream.getvalue().splitlines()[-1].endswith('20/104 runs, 31 s elapsed, 24 s left')
    progress.update(4, True, 20.0, warm=True)  # measured: 5 s a scalar run; none left of them
    assert stream.getvalue().splitlines()[-1].endswith('24/104 runs, 40 s elapsed, 4 s left')


# --- Ctrl-C, SIGTERM and --resume, with the real processes -------------------------------------------
@pytest.fixture(scope='module')
def interrupt_study(tmp_path_factory) -> Path:
    """Scheme 1 on the dense staircase, one sample a task: 120 runs that finish one after the
    other over some 15-30 s on two workers. One file for every run (summary.json names it)."""
    study = yaml.safe_load((CONFIG / 'studies' / 'robustness.yaml').read_text())
    study.update(trajectories=['dense'], schemes=['1'], samples=120, batch_size=1)
    path = tmp_path_factory.mktemp('study') / 'interrupt.yaml'
    path.write_text(yaml.safe_dump(study))
    return path


@pytest.fixture(scope='module')
def uninterrupted(tmp_path_factory, interrupt_study):
    """The study run to its end without a signal, on one worker: its folder."""
    out = tmp_path_factory.mktemp('uninterrupted') / 'out'
    done = run(['--study', str(interrupt_study), '--out', str(out), '--workers', '1'], ROOT)
    assert done.returncode == 0, done.stderr
    return out


def live_children(pid: int) -> list[int]:
    found = subprocess.run(['pgrep', '-P', str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in found.split()]


def alive(pid: int) -> bool:
    try:
        status = Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return False
    return 'State:\tZ' not in status  # a zombie no init reaps here has ended


@pytest.mark.timeout(400)
@pytest.mark.parametrize('signum, to_group, status', [
    (2, True, 130),    # SIGINT to the process group: a terminal's Ctrl-C
    (15, False, 143),  # SIGTERM to the process alone
], ids=['sigint-to-the-group', 'sigterm-to-the-process'])
def test_a_signal_keeps_the_finished_runs_and_resume_completes_the_study(
        tmp_path, interrupt_study, uninterrupted, signum, to_group, status):
    """Once some runs have finished, the signal: one line, the exit status, no traceback and no
    warning (Dask's, the resource tracker's), no worker left; runs.csv holds the finished rows,
    summary.json says partial and how many of how many. ``--resume DIR`` then runs the rest: the
    files equal the uninterrupted run's, byte for byte."""
    import signal as signals
    out = tmp_path / 'out'
    proc = subprocess.Popen([str(SCRIPT), '--study', str(interrupt_study), '--out', str(out),
                             '--workers', '2'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ, WMR_ROOT=str(ROOT)),
                            start_new_session=True)
    lines = []
    for line in proc.stderr:
        lines.append(line)
        if re.search(r'\] ([5-9]|\d\d)/120 runs', line):
            break
    else:
        pytest.fail('no progress line: ' + ''.join(lines))
    workers = live_children(proc.pid)
    (os.killpg if to_group else os.kill)(proc.pid, signum)
    stdout, rest = proc.communicate(timeout=120)
    stderr = ''.join(lines) + rest
    assert proc.returncode == status, stderr
    assert 'Traceback' not in stderr and 'WARNING' not in stderr and 'leaked' not in stderr, stderr
    assert 'Warning' not in stderr, stderr
    after = [line for line in rest.splitlines() if not line.startswith('[monte_carlo] [')]
    name = signals.Signals(signum).name
    assert len(after) == 1 and after[0].startswith(f'[monte_carlo] interrupted ({name}): '), rest
    time.sleep(0.5)
    assert not [pid for pid in workers if alive(pid)], 'a process of the cluster is still running'

    summary = json.loads((out / 'summary.json').read_text())
    with open(out / 'runs.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert summary['partial'] is True and summary['runs_total'] == 120
    assert 5 <= summary['runs_done'] == len(rows) < 120
    assert f"{summary['runs_done']} of 120 runs kept in {out}" in after[0]
    with open(uninterrupted / 'runs.csv', newline='') as f:
        full = {row['sample']: row for row in csv.DictReader(f)}
    for row in rows:  # each finished row is the uninterrupted run's row of that sample
        assert row == full[row['sample']]

    resumed = run(['--resume', str(out), '--workers', '2'], ROOT)
    assert resumed.returncode == 0, resumed.stderr
    assert f"120 runs (120 samples x 1 schemes x 1 trajectories, {120 - len(rows)} of them left)" \
        in resumed.stderr
    assert f'{len(rows) + 1}/120 runs' in resumed.stderr  # it counts on from the kept ones
    for name in ('runs.csv', 'summary.json'):
        assert (out / name).read_bytes() == (uninterrupted / name).read_bytes(), name
    assert json.loads((out / 'summary.json').read_text())['partial'] is False


def test_resume_refuses_a_folder_without_a_study_and_a_changed_study(tmp_path, uninterrupted):
    empty = tmp_path / 'empty'
    empty.mkdir()
    result = run(['--resume', str(empty)], ROOT)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert 'cannot read' in result.stderr and 'summary.json' in result.stderr
    copy = tmp_path / 'copy'
    shutil.copytree(uninterrupted, copy)
    summary = json.loads((copy / 'summary.json').read_text())
    summary['study']['seed'] += 1
    (copy / 'summary.json').write_text(json.dumps(summary))
    result = run(['--resume', str(copy)], ROOT)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert 'the study differs' in result.stderr and 'seed' in result.stderr
    result = run(['--resume', str(uninterrupted), '--samples', '3'], ROOT)
    assert result.returncode == 2 and 'not with --samples' in result.stderr


def test_a_params_file_is_read_by_every_run_and_recorded_with_its_digest(tmp_path):
    """--params-file (here the second-order observer variant): every row is the batch runner's run
    of its sample with the file read after the config files, not the one without it, and
    summary.json records the file with the SHA-256 of its text (what --resume checks)."""
    import hashlib

    from wmr_scenario.scenario import load_scenario
    from wmr_robustness.batch import BatchRunner
    config = small_config(tmp_path)
    study_file = config / 'studies' / 'one.yaml'
    study = yaml.safe_load((config / 'studies' / 'small.yaml').read_text())
    study.update(schemes=['1'], samples=2)
    study_file.write_text(yaml.safe_dump(study))
    variant = CONFIG / 'variants' / 'observer_bandwidth.yaml'
    done = run(['--study', str(study_file), '--out', str(tmp_path / 'out'), '--config', str(config),
                '--workers', '1', '--params-file', str(variant)], ROOT)
    assert done.returncode == 0, done.stderr
    with open(tmp_path / 'out' / 'runs.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    samples = load_study(str(study_file), str(config)).samples_of(0, 2)
    with_file = BatchRunner(load_scenario('polyline', '1', str(config), [str(variant)]),
                            samples).run().metrics
    without = BatchRunner(load_scenario('polyline', '1', str(config)), samples).run().metrics
    for row, want, other in zip(rows, with_file, without):
        assert float(row['max_angular_accel_radps2']) == want['max_angular_accel_radps2']
        assert want['max_angular_accel_radps2'] != other['max_angular_accel_radps2']
    recorded = json.loads((tmp_path / 'out' / 'summary.json').read_text())['study']['params_files']
    assert recorded == [{'path': str(variant),
                         'sha256': hashlib.sha256(variant.read_bytes()).hexdigest()}]
