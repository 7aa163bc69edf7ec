#!/usr/bin/env bash
# The soak of the graph's stop: N consecutive short runs (Scheme 1 on a one-corner polyline) in each
# layout, every second one stopped by SIGINT at a random moment; prints each run and, per layout,
# how many processes had to be killed at their stop (the target: 0).
#   scripts/soak.sh N [--layout composed|processes] [--out DIR] [--seed S]
# Each run is on this shell's ROS_DOMAIN_ID (a random one if unset); --out keeps the runs.
# Exit status 0: nothing killed and every run ended 0 or 130; 1 otherwise; 2 bad arguments.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/lib/usage.sh"
script_help "$@"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$ROOT/scripts/setup.sh" >&2
set +u; source "$ROOT/scripts/env.sh"; set -u
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
exec python -m wmr_bringup.soak "$@"
