#!/usr/bin/env bash
# The whole test suite: ruff over every package, then mypy over every package beside the unit tests
# of the cores, in-process and multi-process graph tests.
# Sets the workspace up first (scripts/setup.sh).
#   scripts/test.sh [PYTEST_ARGS...]   e.g. scripts/test.sh src/wmr_common -k codec
# Extra arguments go to pytest (its own options: .venv/bin/python -m pytest --help); ruff and mypy run
# over the whole workspace either way.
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
# Lint first, then types beside the tests (ruff.toml, mypy.ini): a report of either fails the test
# command with its output. mypy takes about a minute of one core from a fresh clone; beside pytest it
# costs the suite much less than that in wall time.
echo "[test] ruff check" >&2
python -m ruff check --quiet .
MYPY_LOG="$(mktemp)"
trap 'rm -f "$MYPY_LOG"' EXIT
echo "[test] mypy, beside the tests (its report, if any, is printed when it ends)" >&2
( python -m mypy >"$MYPY_LOG" 2>&1 || { echo "[test] mypy:" >&2; cat "$MYPY_LOG" >&2; exit 1; } ) &
MYPY_PID=$!
# Every test session on its own DDS domain, nothing announced beyond loopback.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID" >&2
# Two tests at a time on a 2-core machine (pytest-xdist, one worker per logical CPU, at most 4): most tests
# wait on processes, discovery or real time for much of their run. A file's tests stay on one
# worker (its module fixtures, such as a shared graph run, run once). conftest.py gives each worker
# its own domains. `scripts/test.sh -n 0 ...` runs in one process.
status=0
python -m pytest -n logical --maxprocesses 4 --dist loadfile "$@" || status=$?
if ! wait "$MYPY_PID"; then
  echo "[test] failed: mypy reported errors (above)" >&2
  [ "$status" -ne 0 ] || status=1
fi
exit "$status"
