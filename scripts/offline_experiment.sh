#!/usr/bin/env bash
# The paper's comparison offline (the cores composed in one loop, no ROS), and the Pareto front:
#   scripts/offline_experiment.sh --out DIR [--no-variants] [--scheme NAME ...] [--trajectory NAME ...]
#                                 [--params-file FILE ...]
# writes DIR/results.json, DIR/table.md, DIR/report.md, DIR/summary.json and the PNG figures, then
# DIR/pareto.png, DIR/pareto.md and DIR/pareto.json (wmr_analysis.pareto).
# The schemes are those of config/experiment.yaml (experiment.schemes; one that has no
# config/supervisor_NAME.yaml yet is skipped with one line); --scheme NAME (repeatable) runs
# those instead. Scheme 3's corner-rate sweep (experiment.pareto) runs beside the experiment, on
# the second core; with --trajectory or --params-file (another experiment than the configured
# one) the sweep and the front are left out. DIR must be new or empty (else one line, exit 2).
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/lib/usage.sh"
script_help "$@"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ -z "${WMR_ROOT:-}" ]; then
  [ -d "$ROOT/install" ] || bash "$ROOT/scripts/setup.sh"
  set +u; source "$ROOT/scripts/env.sh"; set -u
fi
out="" schemes_given=0 help=0 other=0
args=("$@")
for ((i = 0; i < ${#args[@]}; i++)); do
  case "${args[i]}" in
    --out) out="${args[i + 1]:-}" ;;
    --out=*) out="${args[i]#--out=}" ;;
    --scheme|--scheme=*) schemes_given=1 ;;
    --trajectory|--trajectory=*|--params-file|--params-file=*) other=1 ;;
    -h|--help) help=1 ;;
  esac
done
if [ "$help" = 1 ] || [ -z "$out" ]; then
  exec python -m wmr_analysis.experiment offline "$@"   # its usage, or its error for a missing --out
fi
if [ "$schemes_given" = 0 ]; then
  schemes=$(python -m wmr_analysis.pareto schemes) || exit 2
  for scheme in $schemes; do args+=(--scheme "$scheme"); done
fi
# Every argument and parameter file is checked before anything runs or is written.
python -m wmr_analysis.experiment offline --check "${args[@]}" || exit $?
if [ "$other" = 1 ]; then
  echo "[offline_experiment] --trajectory or --params-file given: no Pareto sweep" >&2
  exec python -m wmr_analysis.experiment offline "${args[@]}"
fi
mkdir -p "$out"
python -m wmr_analysis.pareto sweep --out "$out" --workers 1 > "$out/pareto_sweep.log" 2>&1 &
sweep=$!
echo "[offline_experiment] the Pareto sweep runs beside the experiment (its log: $out/pareto_sweep.log)" >&2
status=0
# --check found $out empty; the sweep started above writes into it beside the experiment.
python -m wmr_analysis.experiment offline --allow-nonempty-out "${args[@]}" || status=$?
if ! wait "$sweep"; then
  echo "offline_experiment: the Pareto sweep failed ($out/pareto_sweep.log):" >&2
  tail -n 5 "$out/pareto_sweep.log" >&2
  exit 1
fi
cat "$out/pareto_sweep.log"
[ "$status" = 0 ] || exit "$status"
python -m wmr_analysis.pareto front --out "$out"
