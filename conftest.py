"""Test-session isolation: every session on its own DDS domain, discovery on loopback only
(ENVIRONMENT.md). scripts/test.sh sets these; this covers a bare `pytest`."""
import os
import random

os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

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
