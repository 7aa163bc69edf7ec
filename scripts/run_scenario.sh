#!/usr/bin/env bash
# Runs one scenario on the node graph, recorded, until the scenario monitor's verdict: the bring-up
# `ros2 run wmr_bringup run` (docs/nodes.md, "run"), with the same options.
#
#   scripts/run_scenario.sh --trajectory NAME --scheme NAME --out DIR
#                           [--layout composed|processes] [--realtime-factor F
#                           [--realtime-priority P]] [--cpu N] [--params-file EXTRA.yaml ...]
#                           [--namespace NS] [--fault-grace S] [--live-view]
#
#   --layout composed (default): the control loop (plant, trajectory generator, controllers,
#   supervisor) in one process; the recorder, the monitor and the live view each in its own.
#   --layout processes: every node its own process.
#
# Writes DIR/scenario.yaml (this run's parameters), DIR/logs/<process>.log, the bag DIR/bag and
# DIR/run.json (the layout, each process's exit status, the verdict and its reason, the messages
# published and recorded per topic). Exit status: 0 complete; 1 the run failed; 2 bad arguments
# or another graph on the domain in the same namespace; 3 a node refused its parameters;
# 130/143 interrupted.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ "${WMR_ROOT:-}" != "$ROOT" ] || ! command -v ros2 >/dev/null 2>&1; then
  set +u
  # shellcheck disable=SC1091
  source "$ROOT/scripts/env.sh"
  set -u
fi
exec ros2 run wmr_bringup run "$@"
