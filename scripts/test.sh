#!/usr/bin/env bash
# The test command: sets up .venv with every extra the tests use (torch pinned to its CPU
# build by scripts/constraints.txt), installs Chromium for the report's browser test, runs pytest.
# Extra arguments go to pytest (e.g. scripts/test.sh -m slow for the long tests).
set -euo pipefail
cd "$(dirname "$0")/.."
HANDREACH_SETUP_CALLER=test scripts/setup-venv.sh test,sb3,human,ray,docs,tutorial,peer -c scripts/constraints.txt
bash scripts/install-browser.sh
# pytest -q prints nothing until the first test ends, and the first ones wait for numba.
# Two workers (pytest-xdist): each takes a file's tests at a time, or a group a file names
# (tests/conftest.py), the longest first; -n 0 after it runs the suite in this process.
echo "test: running pytest on two workers (the first tests compile the numba kernels: about a minute" \
     "the first time, then cached); -rs lists every skipped test with its reason at the end"
exec .venv/bin/python -m pytest -q -rs -n 2 --dist loadgroup --no-loadscope-reorder "$@"
