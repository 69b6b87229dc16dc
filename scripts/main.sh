#!/usr/bin/env bash
# The main job: offline comparison, four recorded ROS 2 graph runs (passive and fl_lqr on both
# paper scenarios) and the report built from the bags. Sets up .venv on first use.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/setup_venv.sh"
cd "$ROOT"
exec "$VENV_PY" -m susp_ros.job "$@"
