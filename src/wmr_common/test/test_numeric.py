"""The compiled step rules' on-disk cache follows their sources across files
(``wmr_common.numeric.jit``): numba's own cache checks only the defining file, so a compiled
caller in another file would keep the machine code of a callee that has since changed."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

CALLEE = '''
from numba import njit
from wmr_common.numeric import jit

@{decorator}
def f():
    return {value}
'''
CALLER = '''
from numba import njit
from wmr_common.numeric import jit
from wmr_stamp_callee import f

@{decorator}
def g():
    return f() + 0.5
'''


def call_g(folder: Path) -> str:
    env = dict(os.environ, PYTHONPATH=f'{folder}{os.pathsep}{os.environ.get("PYTHONPATH", "")}')
    env.pop('NUMBA_CACHE_DIR', None)
    done = subprocess.run([sys.executable, '-c', 'import wmr_stamp_caller; print(wmr_stamp_caller.g())'],
                          capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def run_twice(folder: Path, decorator: str) -> tuple[str, str]:
    """g() in a fresh process (its machine code cached), then again after f's source changed
    (f's file only: g's file, and so numba's own stamp for g, stay as they were)."""
    folder.mkdir()
    (folder / 'wmr_stamp_caller.py').write_text(textwrap.dedent(CALLER.format(decorator=decorator)))
    (folder / 'wmr_stamp_callee.py').write_text(CALLEE.format(decorator=decorator, value='1.0'))
    first = call_g(folder)
    assert list((folder / '__pycache__').glob('wmr_stamp_caller.g-*.nbi')), 'g was not cached'
    (folder / 'wmr_stamp_callee.py').write_text(CALLEE.format(decorator=decorator, value='2.0'))
    return first, call_g(folder)


def test_a_caller_compiled_before_its_callee_changed_runs_the_new_callee(tmp_path):
    assert run_twice(tmp_path / 'stamped', 'jit') == ('1.5', '2.5')


def test_numba_s_own_cache_alone_would_run_the_old_callee(tmp_path):
    """Why the stamp: the same two files under plain ``njit(cache=True)`` give the old f's value
    after the edit (if a numba release fixes this, this test says so and the stamp can go)."""
    assert run_twice(tmp_path / 'plain', 'njit(cache=True)') == ('1.5', '1.5')
