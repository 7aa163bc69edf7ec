"""The types: mypy (pinned in requirements.txt, configured in mypy.ini) over every package, the
tests and conftest.py, with the venv's interpreter, so that numpy's and rclpy's own type information
is used. It runs as a test so that it runs beside the others (conftest.py puts it first); its report
is the failure's message."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_mypy_reports_nothing():
    result = subprocess.run([sys.executable, '-m', 'mypy'], cwd=ROOT, capture_output=True, text=True,
                            timeout=540)
    assert result.returncode == 0, f'mypy (mypy.ini):\n{result.stdout}{result.stderr}'
    assert 'Success: no issues found' in result.stdout, result.stdout
