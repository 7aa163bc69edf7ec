#!/usr/bin/env bash
# The paper's comparison offline (the cores composed in one loop, no ROS):
#   scripts/offline_experiment.sh --out DIR [--no-variants] [--scheme NAME ...]
# writes DIR/results.json, DIR/table.md, DIR/report.md, DIR/summary.json and the PNG figures.
# --scheme NAME (repeatable) runs the scheme config/supervisor_NAME.yaml on both staircases instead
# of the default 1 and 2.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/lib/usage.sh"
script_help "$@"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ -z "${WMR_ROOT:-}" ]; then
  [ -d "$ROOT/install" ] || bash "$ROOT/scripts/setup.sh"
  set +u; source "$ROOT/scripts/env.sh"; set -u
fi
exec python -m wmr_analysis.experiment offline "$@"
