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
import time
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
        if CASE in ('signal', 'slow_destroy', 'slow_after_spin'):
            os.kill(os.getpid(), signal.SIGTERM)
            return
        raise RuntimeError('a bug in a callback')

    def destroy_node(self):
        if CASE == 'slow_destroy':
            time.sleep(2.5)  # past SLOW_CLEANUP: a teardown that hangs
        super().destroy_node()

def after_spin(node):
    if CASE == 'slow_after_spin':
        time.sleep(2.5)  # the node's own work, as the recorder closing a large bag
    print('after_spin', flush=True)
    return 0

sys.exit(run_node(Ends, [], after_spin=after_spin, exit_process=CASE.startswith('slow')))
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


def test_a_teardown_that_hangs_says_where_and_the_nodes_own_work_does_not():
    """A node process (run_node's exit_process) whose destroy_node is still running 2 s on prints
    each thread's stack, naming the call; one whose after_spin takes as long prints nothing of
    the kind. Both end with status 0 and the after_spin line."""
    slow = run('slow_destroy')
    assert slow.returncode == 0 and slow.stdout.splitlines() == ['after_spin'], slow.stderr
    assert 'most recent call first' in slow.stderr and 'destroy_node' in slow.stderr, slow.stderr
    work = run('slow_after_spin')
    assert work.returncode == 0 and work.stdout.splitlines() == ['after_spin'], work.stderr
    assert 'most recent call first' not in work.stderr, work.stderr
