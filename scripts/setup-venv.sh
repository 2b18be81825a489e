#!/usr/bin/env bash
# Create .venv (if missing) and install handreach with the given extras into it.
# Usage: scripts/setup-venv.sh [EXTRAS] [PIP ARGS...]   e.g. scripts/setup-venv.sh test,sb3,human -c scripts/constraints.txt
# Every step that can take more than a few seconds is announced first, with its usual length:
# a first install is minutes of downloads, and a silent one looks hung.
set -euo pipefail
cd "$(dirname "$0")/.."
extras="${1:-}"
shift || true

if ! python3 -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
  echo "setup-venv: handreach needs python3 >= 3.11; python3 here is $(python3 --version 2>&1 || echo missing)" >&2
  exit 1
fi
if [ ! -x .venv/bin/python ]; then
  echo "setup-venv: creating .venv with $(python3 --version) (a few seconds)"
fi
python3 -m venv .venv

# pip's own output, not -q: one line per package it collects, downloads and installs. Its
# progress bars only on a terminal; in a log (CI) they would be pages of redraws. (The +
# expansion below: bash 3.2, macOS's, calls an empty array unbound under set -u.)
if [ -t 1 ]; then
  progress=()
else
  progress=(--progress-bar off)
fi
echo "setup-venv: upgrading pip in .venv (a few seconds)"
.venv/bin/python -m pip install ${progress[@]+"${progress[@]}"} --upgrade pip
# The lengths: the 2-core dev machine under load, first install (pip's cache empty); a later run
# only checks what is installed and takes seconds.
if [ -n "$extras" ]; then
  echo "setup-venv: installing handreach and its extras $extras into .venv" \
       "(about 4 minutes the first time: torch, ray and the others are large; seconds once installed)"
  .venv/bin/python -m pip install ${progress[@]+"${progress[@]}"} -e ".[${extras}]" "$@"
else
  echo "setup-venv: installing handreach into .venv (about 2 minutes the first time: numpy, numba, scipy," \
       "matplotlib and the others; seconds once installed)"
  .venv/bin/python -m pip install ${progress[@]+"${progress[@]}"} -e . "$@"
fi
echo "setup-venv: .venv holds handreach $(.venv/bin/python -c 'import handreach; print(handreach.__version__)')"
# The scripts that call this one print the line at their own end instead.
if [ -z "${HANDREACH_SETUP_CALLER:-}" ]; then
  echo "To use its commands (handreach, python experiments/..., pytest) in this shell, type:"
  echo "source .venv/bin/activate"
fi
