#!/usr/bin/env bash
# Parameters chosen by the robustness study (docs/robustness.md, "Tuning"; README.md):
#   scripts/tune.sh --study FILE --scheme NAME --space SPACE.yaml --trials N --samples M --out DIR
#                   [--trajectory NAME] [--scheduler ADDRESS] [--workers N] [--config DIR]
#                   [--params-file FILE]
#   scripts/tune.sh --resume DIR [--trials N] [--scheduler ADDRESS] [--workers N]
# searches the parameters of SPACE.yaml (each with its range; config/studies/tune_scheme3.yaml) with
# optuna: the objectives are the p95 completion time and worst corner overshoot over the study's
# first M perturbed plants, the limits at p99 a constraint; the first trial is the defaults. Each
# trial is a Dask task (a LocalCluster of --workers processes unless --scheduler). Writes
# DIR/best.yaml (a parameter file that --params-file takes in every command), DIR/trials.csv and
# DIR/front.png. Ctrl-C or SIGTERM keeps the finished trials and exits 130 (143); --resume DIR
# continues the search.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/lib/usage.sh"
script_help "$@"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ -z "${WMR_ROOT:-}" ]; then
  bash "$ROOT/scripts/setup.sh" >&2
  set +u; source "$ROOT/scripts/env.sh"; set -u
fi
exec python -m wmr_robustness.tune "$@"
