#!/usr/bin/env bash
# The long load runs of the fault-tolerance issue (not in CI): 10 min of sim time in lock-step and
# 60 s realtime at 1 kHz, both recorded; checks drops, memory and NaN. LOAD_LOCKSTEP_S / LOAD_REALTIME_S
# shorten them. Prints each node's peak RSS at start and end.
# Then START_RACE_RUNS (24) starts of the four nodes at once, plant first and last (test_start_order.py).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/setup_venv.sh"
cd "$ROOT"
exec "$VENV_PY" -m pytest -m load -s -q test/test_load.py test/test_start_order.py "$@"
