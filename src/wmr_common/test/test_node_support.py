"""``run_node``: how a node process ends. Each case runs in a process of its own, since run_node
initialises and shuts down rclpy's default context and installs its signal handlers."""
from __future__ import annotations

import subprocess
import sys

import pytest

# A node whose timer callback ends the process the way the case names; run through run_node.
PROGRAM = '''
import os
import signal
import sys
import rclpy
from rclpy.node import Node
from wmr_common.node_support import run_node

CASE = sys.argv[1]

class Ends(Node):
    def __init__(self):
        super().__init__('ends')
        self.create_timer(0.05, self.end)

    def end(self):
        context = rclpy.get_default_context()
        if CASE == 'error_after_shutdown':
            context.shutdown()  # what SIGINT does, then the take fails
            raise RuntimeError("Unable to convert call argument '0' to Python object")
        if CASE == 'error_after_stop_request':  # SIGINT has come, then the take fails
            os.kill(os.getpid(), signal.SIGINT)
            raise RuntimeError("Unable to convert call argument '0' to Python object")
        if CASE == 'signal':
            os.kill(os.getpid(), signal.SIGTERM)
            return
        raise RuntimeError('a bug in a callback')

sys.exit(run_node(Ends, [], after_spin=lambda node: print('after_spin', flush=True) or 0))
'''


def run(case: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-c', PROGRAM, case], capture_output=True, text=True,
                          timeout=60)


@pytest.mark.parametrize('case', ['error_after_shutdown', 'error_after_stop_request', 'signal'])
def test_an_error_from_rclpy_at_the_shutdown_is_a_clean_exit(case):
    done = run(case)
    assert done.returncode == 0, done.stderr
    assert 'Traceback' not in done.stderr
    assert done.stdout.splitlines() == ['after_spin']  # the summary still comes


def test_an_error_while_the_context_is_up_is_not_hidden():
    done = run('error_while_running')
    assert done.returncode != 0
    assert 'a bug in a callback' in done.stderr
