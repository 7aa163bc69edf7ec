#!/usr/bin/env bash
# The whole test suite: ruff and mypy over every package, then unit tests of the cores, in-process and
# multi-process graph tests.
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
# Lint and types first (ruff.toml, mypy.ini): a report fails the test command with its output.
echo "[test] ruff check" >&2
python -m ruff check --quiet .
echo "[test] mypy" >&2
python -m mypy
# Every test session on its own DDS domain, nothing announced beyond loopback.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID" >&2
# Two tests at a time on a 2-core machine (pytest-xdist, one worker per logical CPU, at most 4): most tests
# wait on processes, discovery or real time for much of their run. A file's tests stay on one
# worker (its module fixtures, such as a shared graph run, run once). conftest.py gives each worker
# its own domains. `scripts/test.sh -n 0 ...` runs in one process.
exec python -m pytest -n logical --maxprocesses 4 --dist loadfile "$@"
