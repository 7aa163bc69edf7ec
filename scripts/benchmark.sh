#!/usr/bin/env bash
# Lockstep performance: the graph's step time against bare rclpy publish/subscribe in the same
# topology, multi-process and single-process, measured in one run (docs/results.md).
#   scripts/benchmark.sh [--floor-steps N] [--json FILE]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$ROOT/scripts/setup.sh"
set +u; source "$ROOT/scripts/env.sh"; set -u
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
exec python -m wmr_analysis.benchmark "$@"
