"""The Kanayama scheme from its own file (``--scheme-file``), run by the bring-up in both layouts on
the short polyline (each on a DDS domain of its own, at once) and by the offline runner: both
complete at the same step, their bags' /odom are the offline runner's step by step, bit for bit, and
in the ``processes`` layout the kind runs in a controller process of its own (``ros2 run
wmr_controllers controller``), which found it through its entry point.

Then a robustness study that lists the scheme file: the batch runner runs the kind compiled, in a
kernel of its own (``wmr_robustness.kernels``), with no line about a scalar path, and its rows are
the scalar offline runner's figures."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / 'test'))
from scenario_process import ROOT as _ROOT, domain_id, odom_sequence, ros_env
from scenario_process import short_run_parameters
from wmr_common.graph import write_parameter_file

SCHEME = Path(__file__).resolve().parents[1] / 'config' / 'supervisor_kanayama.yaml'
assert _ROOT == ROOT


def bring_up(out: Path, layout: str, params: Path, domain: int) -> subprocess.Popen:
    out.parent.mkdir(parents=True, exist_ok=True)
    return subprocess.Popen(
        ['ros2', 'run', 'wmr_bringup', 'run', '--trajectory', 'polyline', '--scheme-file',
         str(SCHEME), '--out', str(out), '--layout', layout, '--params-file', str(params)],
        stdout=open(f'{out}.stdout', 'w'), stderr=open(f'{out}.stderr', 'w'), cwd=ROOT,
        env=ros_env(domain), start_new_session=True)


@pytest.mark.timeout(900)
def test_the_scheme_file_runs_in_both_layouts_as_offline_step_by_step(tmp_path):
    from wmr_scenario.offline_runner import simulate
    from wmr_scenario.scenario import load_scenario
    params = write_parameter_file(tmp_path / 'short.yaml', short_run_parameters())
    domains = [domain_id()]
    while len(domains) < 2:
        domains += [d for d in [domain_id()] if d not in domains]
    runs = {layout: bring_up(tmp_path / layout, layout, params, domain)
            for layout, domain in zip(('composed', 'processes'), domains)}
    try:
        codes = {layout: run.wait(600) for layout, run in runs.items()}
    finally:
        for run in runs.values():
            if run.poll() is None:
                run.kill()
    for layout, code in codes.items():
        assert code == 0, (tmp_path / f'{layout}.stdout').read_text()[-3000:] + \
            (tmp_path / f'{layout}.stderr').read_text()[-3000:]
    records = {layout: json.loads((tmp_path / layout / 'run.json').read_text()) for layout in runs}
    # the controller of the processes layout: a process of its own, the generic executable
    node = records['processes']['nodes']['kanayama_controller']
    assert node['process'] == 'kanayama_controller'
    log = (tmp_path / 'processes' / 'logs' / 'kanayama_controller.log').read_text()
    assert 'kanayama controller ready' in log
    offline = simulate(load_scenario('polyline', str(SCHEME), extra_files=[str(params)])).data
    assert offline.transitions  # it turns on the spot at the corner
    end = round(offline.t[-1] * 1e9)
    reasons = {layout: r['verdict']['reason'] for layout, r in records.items()}
    assert len(set(reasons.values())) == 1, reasons  # the same verdict line: the same step
    odom = {layout: [row for row in odom_sequence(tmp_path / layout / 'bag') if row[0] <= end]
            for layout in runs}
    assert [row[0] for row in odom['composed']] == [k * 1_000_000 for k in range(len(offline.t))]
    assert odom['composed'] == odom['processes']
    assert [row[:3] for row in odom['composed']] == [
        (round(t * 1e9), x, y) for t, x, y in zip(offline.t, offline.x, offline.y)]


@pytest.mark.timeout(900)
def test_a_study_of_the_scheme_file_runs_compiled_with_the_scalar_runner_s_figures(tmp_path):
    from wmr_analysis.metrics import compute_metrics
    from wmr_scenario.offline_runner import simulate
    from wmr_robustness.monte_carlo import FIGURES
    from wmr_robustness.study import load_study
    study_file = tmp_path / 'study.yaml'
    study_file.write_text(
        f'schemes: ["{SCHEME}"]\ntrajectories: [polyline]\nsamples: 2\nseed: 7\nbatch_size: 2\n'
        'limit_tolerance: 0.05\nperturbations:\n  mass_scale: {uniform: [0.9, 1.1]}\n'
        '  noise_position: {uniform: [0.0, 0.001]}\n')
    out = subprocess.run([sys.executable, '-m', 'wmr_robustness.monte_carlo', '--study',
                          str(study_file), '--out', str(tmp_path / 'out'), '--workers', '1'],
                         capture_output=True, text=True, timeout=800, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    assert 'scalar offline runner' not in out.stderr, out.stderr
    rows = (tmp_path / 'out' / 'runs.csv').read_text().splitlines()
    assert len(rows) == 3
    # each row is the scalar runner's run of its sample
    from wmr_scenario.scenario import load_scenario
    import csv
    cfg = load_scenario('polyline', str(SCHEME))
    study = load_study(str(study_file))
    for row, p in zip(csv.DictReader(rows), study.samples_of(0, 2)):
        expected = compute_metrics(simulate(cfg, perturbation=p).data, cfg.scenario)
        assert row['completed'] == ('true' if expected['completed'] else 'false')
        for key in ('completion_time_s', 'max_corner_overshoot_m', 'max_angular_accel_radps2'):
            if expected[key] is not None:
                assert float(row[key]) == expected[key], key
    assert set(FIGURES) <= set(rows[0].split(','))
