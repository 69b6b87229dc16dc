#!/usr/bin/env bash
# The bump feasibility bound on the paper's 5 s bumps (docs/bound.md, "The bumps"): for each run of
# RUNS below, python -m susp_ros.bound bumps (both situations, the commands held 10 ms, the starts
# passive and bounded_hybrid, IPOPT at most 300 iterations per start) into report/bound/bumps/<name>/
# (bumps.json and each situation's best sequence), then the bound study's report (which lists them)
# and the README regenerated (bash scripts/bound.sh --report-only). The ideal valve is not a run:
# bounded_hybrid meets all 16 targets with it by switching every period, which a 10 ms hold cannot.
#
#   bash scripts/bound_bumps.sh
#
# A run whose folder holds a bumps.json (solved, or unsolved: IPOPT converged from no start, each
# start's last iterate replayed and recorded, no result) is not run again (remove the folder to
# recompute it). About 20 min per start on this project's 2-core machines.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
[ $# -eq 0 ] || { echo "error: $1: scripts/bound_bumps.sh takes no options (its runs are in the script)" >&2; exit 2; }
RUNS=(
  "tau_10ms --valve-tau 0.01"
  "tau_20ms --valve-tau 0.02"
  "tau_20ms_unilateral --valve-tau 0.02 --set vehicle.tire_contact=unilateral"
)
cd "$ROOT"
source "$ROOT/scripts/setup_venv.sh"
status=0
for spec in "${RUNS[@]}"; do
  read -r -a words <<< "$spec"
  name="${words[0]}"
  out="report/bound/bumps/$name"
  if [ -f "$out/bumps.json" ]; then
    echo "[bound bumps] $name: stored in $out, not run again" >&2
    continue
  fi
  mkdir -p "$out"
  echo "[bound bumps] $name" >&2
  if ! "$VENV_PY" -m susp_ros.bound bumps "${words[@]:1}" --out "$out"; then
    echo "[bound bumps] $name: no result (above; what each start gave is in $out/bumps.json when IPOPT ran)" >&2
    rmdir "$out" 2>/dev/null || true  # (a folder a refusal left empty)
    status=1
  fi
done
bash "$ROOT/scripts/bound.sh" --report-only
exit $status
