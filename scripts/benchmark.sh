#!/usr/bin/env bash
# The graph's speed: lockstep step time against one middleware round trip (ping-pong) and bare rclpy
# publish/subscribe in the same topology, deliveries per step, and real time; in one run
# (multi-process and single-process; docs/results.md, "Performance").
#   scripts/benchmark.sh [--floor-steps N] [--realtime-factors F,F] [--realtime-priority P] [--json FILE]
#   scripts/benchmark.sh --live-view PAIRS [--json FILE]   (the live view's cost on the step time)
#   scripts/benchmark.sh --batch [--json FILE]: the batch runner against the offline runner
#   (benchmarks/bench_batch.py)
#   scripts/benchmark.sh --handover [--switches N] [--json FILE]: a switch's deactivate + activate
#   against two bare service calls (benchmarks/bench_handover.py)
# The benchmarks are scripts of the folder benchmarks/, not installed.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/lib/usage.sh"
script_help "$@"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$ROOT/scripts/setup.sh"
set +u; source "$ROOT/scripts/env.sh"; set -u
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
if [ "${1:-}" = "--batch" ]; then shift; exec python "$ROOT/benchmarks/bench_batch.py" "$@"; fi
if [ "${1:-}" = "--handover" ]; then shift; exec python "$ROOT/benchmarks/bench_handover.py" "$@"; fi
exec python "$ROOT/benchmarks/benchmark.py" "$@"
