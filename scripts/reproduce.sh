#!/usr/bin/env bash
# The paper end to end: sets up .venv, trains 1,000,000 trials, evaluates, writes the report.
# Extra arguments go to 'handreach reproduce' (e.g. --out runs/mine --seed 1).
set -euo pipefail
cd "$(dirname "$0")/.."
HANDREACH_SETUP_CALLER=reproduce scripts/setup-venv.sh
# The compile gives no count to show; say up front what comes and how long it takes.
# The length measured by benchmarks/reproduce_time.py (idle) and in issue reports (under load).
echo "reproduce: compiling the numba kernels (about 15 s on an idle 2-core machine, up to 2 minutes under" \
     "load; once per machine, then cached), then 1,000,000 trials (about 30 s idle), the evaluation and the report"
.venv/bin/handreach reproduce "$@"
echo "To use handreach's commands (handreach figures, handreach compare, ...) in this shell, type:"
echo "source .venv/bin/activate"
