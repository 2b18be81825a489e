#!/usr/bin/env bash
# The test command: sets up .venv with every extra the tests use, then runs pytest.
# Extra arguments go to pytest (e.g. scripts/test.sh -m slow for the long tests).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-venv.sh test,sb3,human
exec .venv/bin/python -m pytest -q "$@"
