#!/usr/bin/env bash
# A robustness study on dask.distributed (docs/results.md, "Robustness"; README.md):
#   scripts/monte_carlo.sh --study FILE --out DIR [--samples N] [--trajectory NAME] [--scheduler ADDRESS]
#                          [--workers N] [--config DIR] [--params-file FILE ...]
#   scripts/monte_carlo.sh --resume DIR [--scheduler ADDRESS] [--workers N]
# writes DIR/runs.csv (one row per run), DIR/summary.json and the figures. Without --scheduler the
# batches run on a LocalCluster of --workers processes (default: one per core). DIR must be new or
# empty. --params-file (repeatable) is read after the config files by every run: a variant such as
# config/variants/observer_bandwidth.yaml, or tune.sh's best.yaml. Ctrl-C or SIGTERM writes the
# finished runs (summary.json marked partial) and exits 130 (143); --resume DIR runs only the
# missing runs and writes the complete files.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/lib/usage.sh"
script_help "$@"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ -z "${WMR_ROOT:-}" ]; then
  bash "$ROOT/scripts/setup.sh" >&2
  set +u; source "$ROOT/scripts/env.sh"; set -u
fi
exec python -m wmr_robustness.monte_carlo "$@"
