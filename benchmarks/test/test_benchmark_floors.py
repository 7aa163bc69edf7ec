"""The benchmark's floors run and measure something (scripts/benchmark.sh would otherwise fail
only at its first use): the two-process ping-pong and the same-topology floor in one process,
each for a few hundred steps over the real middleware, and the hand-over benchmark."""
import os
import random
from pathlib import Path

import pytest

import bench_handover  # benchmarks/ (pytest.ini: pythonpath)
import benchmark


@pytest.fixture(autouse=True)
def own_domain(monkeypatch):
    low, high = os.environ.get('WMR_TEST_DOMAINS', '101-232').split('-')  # conftest.py
    monkeypatch.setenv('ROS_DOMAIN_ID', str(random.SystemRandom().randint(int(low), int(high))))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


@pytest.mark.parametrize('typed', [False, True])
def test_the_ping_pong_round_trip_is_measured(typed):
    ms = benchmark.pingpong(300, typed=typed)
    assert 0.0 < ms < 100.0  # a round trip per step; 0.2-0.7 ms on the 2-core machines


def test_the_same_topology_floor_steps_in_one_process():
    ms = benchmark.floor_single(300)
    assert 0.0 < ms < 100.0


SHORT = '/**/trajectory_generator:\n  ros__parameters:\n    polyline:\n' \
    '      waypoints: [0.0, 0.0, 1.0, 0.0, 1.0, 1.0]\n'


def test_a_composed_run_of_the_benchmark_records_every_message(tmp_path):
    """The benchmark's graph run (the bring-up, composed, recorded) on a short polyline: it
    completes, its step time comes from run.json, and the bag holds every /clock, /odom and
    /wheel_states the plant published (steps 0..N, the last one published too)."""
    root = str(Path(__file__).resolve().parents[2])
    short = tmp_path / 'short.yaml'
    short.write_text(SHORT)
    run, _ = benchmark.graph_run(root, str(tmp_path / 'run'), trajectory='polyline',
                                 params=(str(short),))
    assert run['exit_status'] == 0 and run['verdict'].startswith('complete at t=')
    assert {t.rsplit('/', 1)[-1] for t in run['topics']} == {'clock', 'odom', 'wheel_states'}
    assert run['recorded_all']
    assert all(v['published'] == run['steps'] + 1 for v in run['topics'].values())
    assert run['step_ms'] > 0.0 and set(run['cpu_us_per_step']) >= {'loop', 'recorder'}


def test_the_hand_over_benchmark_switches_real_lifecycle_controllers():
    """Every switch's deactivate and activate succeed on the two controller nodes (a failed one
    raises), in blocks of BLOCK, and each way's figures are times."""
    result = bench_handover.measure(2 * bench_handover.BLOCK)
    assert result['switches'] == 2 * bench_handover.BLOCK
    for way in ('handover', 'same_work_by_setbool', 'two_bare_calls'):
        assert 0.0 < result[way]['median_ms'] <= result[way]['p90_ms'] < 1000.0
