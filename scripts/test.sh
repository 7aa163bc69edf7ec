#!/usr/bin/env bash
# The whole test suite: unit tests of the cores, in-process and multi-process graph tests.
# Sets the workspace up first (scripts/setup.sh). Extra arguments go to pytest.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
set +u
# shellcheck disable=SC1091
source scripts/env.sh
set -u
# Every test session on its own DDS domain, nothing announced beyond loopback.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID" >&2
exec python -m pytest "$@"
