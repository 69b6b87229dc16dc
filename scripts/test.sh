#!/usr/bin/env bash
# The test command: lint (ruff) and the whole test suite. Sets up .venv on first use.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/setup_venv.sh"
cd "$ROOT"
echo "[test] ruff check"
"$VENV_PY" -m ruff check .
echo "[test] pytest"
exec "$VENV_PY" -m pytest -q "$@"
