#!/usr/bin/env bash
# The robustness study from scratch: every controller of the study file on its roads, loads, valve
# time constants and bumps (python -m susp_ros.sweep --study), its report (sweep report: robustness.md,
# summary.json, plots, the rows as robustness.parquet) in report/robustness/, and the README's
# robustness table regenerated from it (scripts/update_readme.py).
#
#   bash scripts/robustness.sh [--replace] [--study FILE] [--out DIR] [--workers N | --scheduler ADDR] [--batch N]
#
# An existing output folder is refused unless --replace is given; the new one is built beside it and
# takes its place only when the sweep and the report have succeeded (a failure or Ctrl-C leaves the
# old one as it was). The README is regenerated only for the default folder (report/robustness).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
STUDY="config/studies/robustness.yaml"
OUT="report/robustness"
source "$ROOT/scripts/study_args.sh"
study_args robustness.sh "--replace" "--workers --scheduler --batch" "$@"
REPLACE=0
[ ${#FLAGS[@]} -eq 0 ] || REPLACE=1
cd "$ROOT"
[ -f "$STUDY" ] || fail "--study $STUDY: no such file"
if [ -e "$OUT" ] && [ "$REPLACE" != 1 ]; then
  fail "--out $OUT: exists (nothing is overwritten; --replace to regenerate it)"
fi
source "$ROOT/scripts/setup_venv.sh"
PARENT="$(dirname "$OUT")"
mkdir -p "$PARENT"
NEW="$(mktemp -d "$PARENT/.robustness.XXXXXX")"
trap 'rm -rf "$NEW"' EXIT
STARTED=$(date +%s)
"$VENV_PY" -m susp_ros.sweep --study "$STUDY" --out "$NEW/robustness.parquet" "${PASS[@]}"
"$VENV_PY" -m susp_ros.sweep report "$NEW/robustness.parquet" --out "$NEW"
chmod 755 "$NEW"
rm -rf "$OUT"
mv "$NEW" "$OUT"
trap - EXIT
echo "[robustness] wrote $OUT in $(( $(date +%s) - STARTED )) s"
if [ "$(cd "$OUT" && pwd)" = "$ROOT/report/robustness" ]; then
  "$VENV_PY" scripts/update_readme.py
fi
