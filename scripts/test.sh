#!/usr/bin/env bash
# The test command: lint (ruff), the import layers (import-linter contracts in pyproject.toml) and the
# test suite. Sets up .venv on first use.
#   bash scripts/test.sh [PYTEST_ARGS...]           the whole suite (what CI runs, via .ci/run)
#   bash scripts/test.sh --quick [PYTEST_ARGS...]   the edit-test loop: the same lint and contracts, and the
#                                                   tests of QUICK below (markers: pyproject.toml)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# No ROS process but the smoke graph runs, nothing marked slow (and never the load runs).
QUICK="(not ros or smoke) and not slow and not load"
ARGS=()
if [[ "${1:-}" == "--quick" ]]; then
  shift
  ARGS=(-m "$QUICK")
fi
source "$ROOT/scripts/setup_venv.sh"
cd "$ROOT"
echo "[test] ruff check"
"$VENV_PY" -m ruff check .
echo "[test] lint-imports"
"$(dirname "$VENV_PY")/lint-imports" --no-cache --no-logo
echo "[test] pytest${ARGS:+ -m \"$QUICK\"}"
exec "$VENV_PY" -m pytest -q "${ARGS[@]}" "$@"
