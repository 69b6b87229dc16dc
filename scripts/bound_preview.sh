#!/usr/bin/env bash
# The value of the road ahead on a few cases of the bound study: for each case of CASES below,
# python -m susp_ros.bound preview (docs/bound.md, "The value of the road ahead") with the case's
# scenario and set values and its stored bound (report/bound/cases/<case>.json) as --bound-from,
# horizons 0.1, 0.25, 0.5 and 1 s, re-solved every 100 periods, a 0.15 s tail, the tire price
# searched on whole replays (2 steps); each case's preview.json, preview.md, preview.png and
# sequences in report/bound/preview/<case>/, then the bound study's report (which lists them)
# and the README regenerated (bash scripts/bound.sh --report-only).
#
#   bash scripts/bound_preview.sh
#
# Resumable: a horizon stored in a case's folder by a run of the same settings is not computed
# again once its sequence replays to its J. Hours per case on this project's 2-core machines
# (the 0.25 s horizon of ISO 8608 C, 9 t, 20 m/s: 3,230 s).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
[ $# -eq 0 ] || { echo "error: $1: scripts/bound_preview.sh takes no options (its cases are in the script)" >&2; exit 2; }
CASES=(
  "iso8608-C-1__vehicle.body_mass=9000.0__road.speed=20.0__road.duration=0.75__vehicle.tire_contact=unilateral__valve.time_constant=0.0"
  "iso8608-B-1__vehicle.body_mass=9000.0__road.speed=20.0__road.duration=0.75__vehicle.tire_contact=unilateral__valve.time_constant=0.0"
  "iso8608-D-1__vehicle.body_mass=9000.0__road.speed=20.0__road.duration=0.75__vehicle.tire_contact=unilateral__valve.time_constant=0.0"
)
cd "$ROOT"
source "$ROOT/scripts/setup_venv.sh"
for case in "${CASES[@]}"; do
  record="report/bound/cases/$case.json"
  [ -f "$record" ] || { echo "error: $record: no such case record (run bash scripts/bound.sh first)" >&2; exit 2; }
  mapfile -t case_args < <("$VENV_PY" - "$record" <<'PY'
import json, sys
rec = json.load(open(sys.argv[1]))
if rec["status"] != "solved":
    sys.exit(f"error: {sys.argv[1]}: status {rec['status']}, no bound to measure against")
inputs = dict(rec["inputs"])
print("--scenario"); print(inputs.pop("scenario"))
for key, value in inputs.items():
    print("--set"); print(f"{key}={value}")
PY
)
  [ ${#case_args[@]} -gt 0 ] || exit 2  # (the record's error is on stderr)
  mkdir -p "report/bound/preview/$case"
  echo "[bound preview] $case" >&2
  "$VENV_PY" -m susp_ros.bound preview "${case_args[@]}" --horizons 0.1 0.25 0.5 1 --every 100 --tail 0.15 \
    --tire-price search --price-steps 2 --bound-from "$record" --out "report/bound/preview/$case"
done
bash "$ROOT/scripts/bound.sh" --report-only
