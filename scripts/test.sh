#!/usr/bin/env bash
# The whole test suite: ruff over every package, then the tests: mypy over every package
# (test/test_types.py), unit tests of the cores, in-process and multi-process graph tests.
# Sets the workspace up first (scripts/setup.sh).
#   scripts/test.sh [PYTEST_ARGS...]   e.g. scripts/test.sh src/wmr_common -k codec
# Extra arguments go to pytest (its own options: .venv/bin/python -m pytest --help); ruff runs over
# the whole workspace either way, mypy when test/test_types.py is among the tests.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/lib/usage.sh"
script_help "$@"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
set +u
# shellcheck disable=SC1091
source scripts/env.sh
set -u
# Lint first (ruff.toml): a report fails the test command with its output. The types (mypy.ini) are
# checked by a test of the suite, test/test_types.py, which runs beside the others (mypy takes about
# a minute of one core from a fresh clone).
echo "[test] ruff check" >&2
python -m ruff check --quiet .
# Every test session on its own DDS domain, nothing announced beyond loopback.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID" >&2
# Two tests at a time on a 2-core machine (pytest-xdist, one worker per logical CPU, at most 4): most tests
# wait on processes, discovery or real time for much of their run. A file's tests stay on one
# worker (its module fixtures, such as a shared graph run, run once). conftest.py gives each worker
# its own domains. `scripts/test.sh -n 0 ...` runs in one process.
exec python -m pytest -n logical --maxprocesses 4 --dist loadfile "$@"
