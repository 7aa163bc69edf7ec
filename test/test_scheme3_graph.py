"""Scheme 3 on the in-process graph gives the offline runner's run, step for step.

A short polyline with one corner uses every mode and edge of ``config/supervisor_3.yaml``, and
with them the path of the rate resets on the graph: the
supervisor sets the generator's ``corner_rate`` parameter, the generator ramps its progress rate
and turns its heading ahead of the corner, and the supervisor reads the corners from the
generator's parameters for its corner signals.
"""
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from wmr_bringup.inprocess import assert_graph_equals_offline, run_in_one_process
from wmr_common.params import default_config_dir
CONFIG = Path(default_config_dir())

from wmr_tools.monitor_node import EXIT_COMPLETE
from wmr_analysis.offline import run_metrics
from wmr_scenario.scenario import load_scenario

WAYPOINTS = [0.0, 0.0, 1.5, 0.0, 1.5, 1.2]  # one left turn at (1.5, 0)


def test_scheme_3_on_the_in_process_graph_equals_offline(tmp_path):
    extra = tmp_path / 'polyline.yaml'
    extra.write_text(yaml.safe_dump({'trajectory_generator': {'ros__parameters': {
        'polyline': {'waypoints': WAYPOINTS}}}}))
    metrics, run = run_metrics(load_scenario('polyline', '3', str(CONFIG), [str(extra)]))
    assert metrics['completed']
    edges = [t['edge'] for t in run.data.transitions]
    assert edges == ['slow', 'begin_turn', 'end_turn', 'resume']
    verdict, odom, transitions, plant = run_in_one_process(
        tmp_path / 'graph', 'polyline', '3', extra_files=[extra], timeout=600.0)
    assert verdict == EXIT_COMPLETE
    records = assert_graph_equals_offline(odom, transitions, run.data)
    assert [r['edge'] for r in records] == edges
    assert all(r['mlf_held'] for r in records)
    assert plant.command_timeouts == 0
