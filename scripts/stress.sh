#!/usr/bin/env bash
# The recorder under load: N real-time runs (Scheme 1 on a one-corner polyline) at HZ beside K busy
# processes and a writer filling the page cache; per run and topic, messages published, recorded
# and lost, and why.
#   scripts/stress.sh [--runs N] [--rate HZ] [--hogs K] [--layout composed|processes] [--no-io]
#                     [--out DIR]
# Defaults: 1 run, 500 Hz, 2 busy processes, the composed layout (--layout is repeatable). Each run
# is on this shell's ROS_DOMAIN_ID (a random one if unset); --out keeps the runs.
# Exit status 0: nothing lost in any run; 1 otherwise; 2 bad arguments; 130 Ctrl-C.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/lib/usage.sh"
script_help "$@"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$ROOT/scripts/setup.sh" >&2
set +u; source "$ROOT/scripts/env.sh"; set -u
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
exec python -m wmr_bringup.stress "$@"
