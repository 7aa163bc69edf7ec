#!/usr/bin/env bash
# The main job: the experiment on the node graph. Sets the workspace up first, then runs every
# scheme of config/experiment.yaml (experiment.schemes: the paper's 1 and 2, Scheme 3 and the Nav2
# peer) on both staircases, each as a node graph of its own recorded to a bag
# (scripts/run_scenario.sh, run directories DIR/<trajectory>-scheme<NAME>), and writes the report
# (report.md, results.json, table.md, figures) into the folder it prints:
#   scripts/experiment.sh [--scheme NAME ...] [--trajectory NAME ...] [--params-file FILE ...]
#                         [--layout composed|processes] [DIR]     (default DIR: runs/<timestamp>)
# --layout composed (default): the control loop of each run in one process, the recorder and the
# monitor in their own; processes: every node its own process.
# DIR must be new or empty and writable: otherwise one line and exit 2, before anything runs.
# --scheme NAME (repeatable) runs the scheme config/supervisor_NAME.yaml instead of those;
# --trajectory NAME (repeatable) runs on that trajectory instead of the two staircases;
# --params-file FILE (repeatable) gives every node of every run a further parameter file.
# Ctrl-C (SIGINT) or SIGTERM stops the current run's graph within seconds (its bag is closed),
# writes the report of the runs that completed, says what was kept, and exits 130.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
CALLER="$PWD"
absolute() { case "$1" in /*) echo "$1" ;; *) echo "$CALLER/$1" ;; esac; }  # as given, from here
cd "$ROOT"
usage() { sed -n '2,${/^#/!q;s/^# \{0,1\}//;p}' "$0"; }
out='' options=()
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --scheme|--trajectory|--params-file|--layout)
      [ $# -ge 2 ] || { echo "experiment.sh: error: $1 needs a value" >&2; exit 2; }
      value="$2"; [ "$1" = --params-file ] && value="$(absolute "$2")"
      options+=("$1" "$value"); shift 2 ;;
    --params-file=*) options+=(--params-file "$(absolute "${1#*=}")"); shift ;;
    --scheme=*|--trajectory=*|--layout=*) options+=("${1%%=*}" "${1#*=}"); shift ;;
    -*) echo "experiment.sh: error: unknown option '$1'" >&2; usage >&2; exit 2 ;;
    *) [ -z "$out" ] || { echo "experiment.sh: error: one DIR only (got '$out' and '$1')" >&2; exit 2; }
       out="$(absolute "$1")"; shift ;;
  esac
done
bash scripts/setup.sh
set +u
# shellcheck disable=SC1091
source scripts/env.sh
set -u
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
exec python -m wmr_analysis.experiment graph --out "${out:-$ROOT/runs/$(date +%Y%m%d-%H%M%S)}" \
  "${options[@]+"${options[@]}"}"
