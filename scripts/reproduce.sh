#!/usr/bin/env bash
# The paper end to end: sets up .venv, trains 1,000,000 trials, evaluates, writes the report.
# Extra arguments go to 'handreach reproduce' (e.g. --out runs/mine --seed 1).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-venv.sh
exec .venv/bin/handreach reproduce "$@"
