#!/usr/bin/env bash
# The bound study: the bound of every case of the study file and every shipped law's gap closure G to
# it (python -m susp_ros.bound study, each case a task on a local Dask cluster on 127.0.0.1), its report
# (summary.json, report.md, g_vs_speed.png and the per-case records cases/*.json) in report/bound/, and
# the README's bound table regenerated from it (scripts/update_readme.py).
#
#   bash scripts/bound.sh [--study FILE] [--out DIR] [--workers N | --scheduler ADDR] [--cases N]
#                         [--time-limit S] [--report-only] [--retry-failed] [--rescore-laws]
#
# Resumable: the cases stored in DIR/cases/ are not computed again (a folder of another study or
# config is refused). The README is regenerated only for the default folder (report/bound).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
STUDY="config/studies/bound.yaml"
OUT="report/bound"
source "$ROOT/scripts/study_args.sh"
study_args bound.sh "--report-only --retry-failed --rescore-laws" "--workers --scheduler --cases --time-limit" "$@"
cd "$ROOT"
[ -f "$STUDY" ] || fail "--study $STUDY: no such file"
source "$ROOT/scripts/setup_venv.sh"  # (exports PYTHONPATH=ROOT: the Dask workers import this checkout)
"$VENV_PY" -m susp_ros.bound study "$STUDY" --out "$OUT" "${FLAGS[@]}" "${PASS[@]}"
if [ "$(cd "$OUT" && pwd)" = "$ROOT/report/bound" ]; then
  "$VENV_PY" scripts/update_readme.py
fi
