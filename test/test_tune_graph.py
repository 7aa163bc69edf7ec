"""The best.yaml of scripts/tune.sh in the graph: a small search of Scheme 3 on the dense staircase,
then the short polyline in the composed graph (real processes) with that file, which completes
with the offline runner's /odom, bit for bit, up to the verdict."""
import subprocess
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenario_process import ROOT, ScenarioRun, domain_id, odom_sequence  # noqa: E402


def test_best_yaml_of_a_search_runs_in_the_graph_as_offline(tmp_path):
    from wmr_scenario.offline_runner import simulate
    from wmr_scenario.scenario import load_scenario
    space = tmp_path / 'space.yaml'
    space.write_text(yaml.safe_dump({'parameters': {'supervisor.corner_rate': [0.5, 1.0],
                                                    'heading_controller.kd[1]': [5.0, 20.0]}}))
    out = tmp_path / 'tune'
    search = subprocess.run(['bash', str(ROOT / 'scripts' / 'tune.sh'), '--study',
                             str(ROOT / 'config' / 'studies' / 'robustness.yaml'), '--scheme', '3',
                             '--space', str(space), '--trajectory', 'dense', '--trials', '4',
                             '--samples', '2', '--workers', '1', '--out', str(out)],
                            capture_output=True, text=True, timeout=600)
    assert search.returncode == 0, search.stderr
    best = out / 'best.yaml'
    with ScenarioRun(tmp_path / 'run', domain_id(), scheme='3', layout='composed',
                     args=('--params-file', str(best))) as run:
        run.wait(300)
    assert run.returncode == 0, run.report()
    cfg = load_scenario('polyline', '3', extra_files=[str(run.params_file), str(best)])
    offline = simulate(cfg).data
    end = round(offline.t[-1] * 1e9)
    assert [row[:3] for row in odom_sequence(run.bag) if row[0] <= end] == [
        (round(t * 1e9), x, y) for t, x, y in zip(offline.t, offline.x, offline.y)]
