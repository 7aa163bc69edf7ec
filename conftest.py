"""Test-session isolation: every session on its own DDS domain, discovery on loopback only
(ENVIRONMENT.md). scripts/test.sh sets these; this covers a bare `pytest`."""
import os
import random

os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

# The machines are shared and busy: a property test is judged by its assertions, not its timing.
try:
    from hypothesis import settings

    settings.register_profile('shared-machine', deadline=None)
    settings.load_profile('shared-machine')
except ImportError:  # pragma: no cover - hypothesis is pinned in requirements.txt
    pass
