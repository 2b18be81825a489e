#!/usr/bin/env bash
# The test command: sets up .venv with every extra the tests use (torch pinned to its CPU
# build by scripts/constraints.txt), installs Chromium for the report's browser test, runs pytest.
# Extra arguments go to pytest (e.g. scripts/test.sh -m slow for the long tests).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-venv.sh test,sb3,human,ray,docs -c scripts/constraints.txt
bash scripts/install-browser.sh
exec .venv/bin/python -m pytest -q "$@"
