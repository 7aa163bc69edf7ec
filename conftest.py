"""Test-session isolation. The tests start nodes and whole graphs under the same node names and
topics as any other run, and two graphs on one DDS domain join into one (every plant's /odom
reaching every controller, every supervisor calling every enable: docs/faults.md, "Isolation is
by domain"). So each test session gets its own ROS_DOMAIN_ID, drawn from 1-100 (the multi-process
tests give each of their graphs one from 101-232, or from the worker's share of them), and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST keeps discovery on this machine: nothing is seen from, or
announced to, other machines.
scripts/test.sh sets both; this covers a bare `pytest`."""
import os
import random

os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

# scripts/test.sh runs the tests on two worker processes (pytest-xdist). Tests of the two run at
# the same time, so each worker is a session of its own: its own session domain (the next ones
# after ROS_DOMAIN_ID, within 1-100) and its own share of 101-232 for the multi-process graphs
# (WMR_TEST_DOMAINS, read by the tests' domain helpers), so that no two tests share a domain.
_worker = os.environ.get('PYTEST_XDIST_WORKER', '')
if _worker.startswith('gw'):
    _index = int(_worker[2:])
    _count = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1'))
    os.environ['ROS_DOMAIN_ID'] = str((int(os.environ['ROS_DOMAIN_ID']) - 1 + _index) % 100 + 1)
    _share = 132 // _count
    os.environ['WMR_TEST_DOMAINS'] = f'{101 + _index * _share}-{100 + (_index + 1) * _share}'

# Property tests (hypothesis): judged by their assertions, not their timing (the machines are shared
# and busy). By default the examples are derived from each test, the same on every run and machine,
# so that a result of the suite -- in CI above all -- reproduces; HYPOTHESIS_PROFILE=explore draws
# fresh random examples on each run, to search further.
try:
    from hypothesis import settings

    settings.register_profile('shared-machine', deadline=None, derandomize=True)
    settings.register_profile('explore', deadline=None)
    settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'shared-machine'))
except ImportError:  # pragma: no cover - hypothesis is pinned in requirements.txt
    pass


def pytest_collection_modifyitems(config, items):
    """The type check (test/test_types.py, about a minute of one core from a fresh clone) first, so
    that it runs beside the others' first minute, not after them."""
    items.sort(key=lambda item: 0 if item.nodeid.startswith('test/test_types.py') else 1)
