#!/usr/bin/env bash
# The preview laws' designs against the bound (docs/bound.md, "A law's designs against the bound"):
# for each law of RUNS below, python -m susp_ros.bound designs scores the designs of its robust
# tuning JSON (the config's values, the tune's sampled points, its best point, and the variants
# named here) on the paper's bumps at 0, 10 and 20 ms, the design subset's roads and the solved
# cases of report/bound, into report/bound/designs/ (designs_<law>.json, .md, .png: the measured
# front of worst bump margin, mean Wk change and worst G), on a local Dask cluster of 2 workers.
#
#   bash scripts/bound_designs.sh
#
# Every run is computed again (on this project's 2-core machines about 11 min for preview_mpc's 50
# designs, 6 for preview_hybrid's 30). It refuses (one line, exit 2) when report/bound's laws were
# scored under another config: bash scripts/bound.sh --rescore-laws first.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
[ $# -eq 0 ] || { echo "error: $1: scripts/bound_designs.sh takes no options (its runs are in the script)" >&2; exit 2; }
RUNS=(
  "report/tuning_preview_mpc_robust.json --variant control.mpc_obstacle_law=none --variant control.mpc_horizon=0.1 --variant control.mpc_horizon=0.2 --variant control.ph_onset_height=0.02"
  "report/tuning_preview_hybrid_robust.json --variant control.ph_horizon=0.2 --variant control.ph_onset_height=0.02"
)
cd "$ROOT"
source "$ROOT/scripts/setup_venv.sh"  # (exports PYTHONPATH=ROOT: the Dask workers import this checkout)
for spec in "${RUNS[@]}"; do
  read -r -a words <<< "$spec"
  echo "[bound designs] ${words[0]}" >&2
  "$VENV_PY" -m susp_ros.bound designs --tuning "${words[@]}" --bound report/bound --out report/bound/designs --workers 2
done
