"""Test-session isolation: every session on its own DDS domain, discovery on loopback only
(ENVIRONMENT.md). scripts/test.sh sets these; this covers a bare `pytest`."""
import os
import random

os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
