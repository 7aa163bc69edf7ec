"""The benchmark's floors run and measure something (scripts/benchmark.sh would otherwise fail
only at its first use): the two-process ping-pong and the same-topology floor in one process,
each for a few hundred steps over the real middleware."""
import os
import random
from pathlib import Path

import pytest

from wmr_analysis import benchmark


@pytest.fixture(autouse=True)
def own_domain(monkeypatch):
    low, high = os.environ.get('WMR_TEST_DOMAINS', '101-232').split('-')  # conftest.py
    monkeypatch.setenv('ROS_DOMAIN_ID', str(random.SystemRandom().randint(int(low), int(high))))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def test_the_ping_pong_round_trip_is_measured():
    ms = benchmark.pingpong(300)
    assert 0.0 < ms < 100.0  # a round trip per step; 0.2-0.7 ms on the 2-core machines


def test_the_same_topology_floor_steps_in_one_process():
    ms = benchmark.floor_single(300)
    assert 0.0 < ms < 100.0


def test_the_loop_in_one_process_with_its_recorder_apart_loses_no_message(tmp_path):
    """The benchmark's one-process loop with the recorder in a process of its own: the run
    completes and the bag holds every /clock, /odom and /wheel_states the plant published."""
    root = str(Path(__file__).resolve().parents[3])
    run = benchmark.one_process(root, str(tmp_path), record=True, trajectory='polyline')
    assert run['verdict'] == 'monitor status 0'
    assert set(run['published']) == {'/clock', '/odom', '/wheel_states'}
    assert run['recorded'] == run['published']
    assert run['published']['/odom'] == run['steps'] + 1  # steps 0..N, the last one published too
