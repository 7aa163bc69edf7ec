#!/usr/bin/env bash
# The main job: the paper's experiment. Sets the workspace up first.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
exec bash scripts/offline_experiment.sh --out "${1:-$ROOT/runs/offline-$(date +%Y%m%d-%H%M%S)}"
