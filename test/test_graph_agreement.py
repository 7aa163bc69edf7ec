"""The whole graph in one process (a private context, one executor) against the offline runner.

Both compose the same cores on the same steps, so a lockstep run of the graph must give the offline
runner's numbers: the same /odom positions (to 1e-6 m or better) and the same figures. Also: two
lockstep runs give identical /odom sequences, Scheme 1 switches at every corner and back, Scheme 2
never.
"""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from wmr_bringup.inprocess import assert_graph_equals_offline, run_in_one_process

from wmr_tools.monitor_node import EXIT_COMPLETE
from wmr_analysis.offline import run_metrics
from wmr_scenario.scenario import load_scenario


@pytest.fixture(scope='module')
def offline():
    out = {}
    for scheme in ('1', '2'):
        metrics, run = run_metrics(load_scenario('dense', scheme))
        out[scheme] = (metrics, run)
    return out


@pytest.mark.parametrize('scheme', ['1', '2'])
def test_one_process_graph_equals_the_offline_runner(tmp_path, offline, scheme):
    verdict, odom, transitions, plant = run_in_one_process(tmp_path, 'dense', scheme)
    assert verdict == EXIT_COMPLETE
    metrics, run = offline[scheme]
    records = assert_graph_equals_offline(odom, transitions, run.data)
    if scheme == '1':
        corners = len(load_scenario('dense', '1').trajectory.corners())
        assert [r['target'] for r in records] == ['turn', 'track'] * corners
    else:
        assert records == []
    assert plant.command_timeouts == 0


def test_two_lockstep_runs_give_identical_odom(tmp_path):
    # 5000 steps of Scheme 1: through the first corner, its switch and the turn on the spot
    first = run_in_one_process(tmp_path / 'a', 'dense', '1', steps=5000)
    second = run_in_one_process(tmp_path / 'b', 'dense', '1', steps=5000)
    assert len(first[2]) >= 1  # a switch happened
    keys = [k for k in sorted(first[1]) if k < 5000 * 1_000_000]
    assert len(keys) == 5000 and keys == [k for k in sorted(second[1]) if k < 5000 * 1_000_000]
    assert [first[1][k] for k in keys] == [second[1][k] for k in keys]
