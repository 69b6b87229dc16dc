#!/usr/bin/env bash
# The bound study: the bound of every case of the study file and every shipped law's gap closure G to
# it (python -m susp_ros.bound study, each case a task on a local Dask cluster on 127.0.0.1), its report
# (summary.json, report.md, g_vs_speed.png and the per-case records cases/*.json) in report/bound/, and
# the README's bound table regenerated from it (scripts/update_readme.py).
#
#   bash scripts/bound.sh [--study FILE] [--out DIR] [--workers N | --scheduler ADDR] [--cases N]
#                         [--time-limit S] [--report-only] [--retry-failed]
#
# Resumable: the cases stored in DIR/cases/ are not computed again (a folder of another study or
# config is refused). The README is regenerated only for the default folder (report/bound).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
STUDY="config/studies/bound.yaml"
OUT="report/bound"
ARGS=()
fail() { echo "error: $*" >&2; exit 2; }
while [ $# -gt 0 ]; do
  case "$1" in
    --report-only|--retry-failed) ARGS+=("$1"); shift ;;
    --study|--out|--workers|--scheduler|--cases|--time-limit)
      [ $# -ge 2 ] || fail "$1: needs a value (see the head of scripts/bound.sh)"
      case "$1" in
        --study) STUDY="$2" ;;
        --out) OUT="$2" ;;
        *) ARGS+=("$1" "$2") ;;
      esac
      shift 2 ;;
    *) fail "$1: unknown option (allowed: --study, --out, --workers, --scheduler, --cases, --time-limit, --report-only, --retry-failed)" ;;
  esac
done
cd "$ROOT"
[ -f "$STUDY" ] || fail "--study $STUDY: no such file"
source "$ROOT/scripts/setup_venv.sh"  # (exports PYTHONPATH=ROOT: the Dask workers import this checkout)
"$VENV_PY" -m susp_ros.bound study "$STUDY" --out "$OUT" "${ARGS[@]}"
if [ "$(cd "$OUT" && pwd)" = "$ROOT/report/bound" ]; then
  "$VENV_PY" scripts/update_readme.py
fi
