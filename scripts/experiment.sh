#!/usr/bin/env bash
# The main job: the paper's experiment on the node graph. Sets the workspace up first, then runs
# both schemes on both staircases, each as a separate multi-process graph recorded to a bag
# (scripts/run_scenario.sh), and writes the report (report.md, results.json, table.md, figures)
# into the folder it prints:   scripts/experiment.sh [DIR]   (default runs/<timestamp>)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
set +u
# shellcheck disable=SC1091
source scripts/env.sh
set -u
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
exec python -m wmr_analysis.experiment graph --out "${1:-$ROOT/runs/$(date +%Y%m%d-%H%M%S)}"
