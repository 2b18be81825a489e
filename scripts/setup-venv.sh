#!/usr/bin/env bash
# Create .venv (if missing) and install handreach with the given extras into it.
# Usage: scripts/setup-venv.sh [EXTRAS] [PIP ARGS...]   e.g. scripts/setup-venv.sh test,sb3,human -c scripts/constraints.txt
set -euo pipefail
cd "$(dirname "$0")/.."
extras="${1:-}"
shift || true
python3 -m venv .venv 2>/dev/null || python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
if [ -n "$extras" ]; then
  .venv/bin/python -m pip install -q -e ".[${extras}]" "$@"
else
  .venv/bin/python -m pip install -q -e . "$@"
fi
