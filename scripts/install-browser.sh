#!/usr/bin/env bash
# Installs Debian's Chromium (and its driver) for tests/test_report_browser.py, which opens
# report.html in a headless browser. Does nothing if /usr/bin/chromium is already there; where
# there is no apt-get (or no way to run it as root), it says so and the browser tests skip
# (pytest -rs prints their reason at the end of the run).
set -euo pipefail
# Where the browser test looks for it; tests/test_setup_scripts.py points this elsewhere to run the
# install steps (with a fake apt-get) on a machine that has Chromium.
chromium="${HANDREACH_CHROMIUM:-/usr/bin/chromium}"
if [ -x "$chromium" ]; then
    exit 0
fi
skip() {
    if [ "${CI:-}" = true ]; then   # tests/test_report_browser.py fails without it in CI
        echo "install-browser: $1: cannot install Chromium, which CI needs: the browser tests will fail" >&2
        exit 1
    fi
    echo "install-browser: $1: not installing Chromium; the browser tests (tests/test_report_browser.py)" \
         "will be skipped, the reason listed at the end of the run"
    exit 0
}
command -v apt-get >/dev/null || skip "no apt-get on this machine"
sudo=""
if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || skip "not root and no sudo"
    sudo="sudo"
fi
echo "install-browser: Debian's chromium and chromium-driver, for the report's browser test" \
     "(tests/test_report_browser.py opens report.html in a headless Chromium); first apt-get update (seconds)"
$sudo apt-get update
# Counted before installing, so that what apt-get adds and upgrades is said before it does it.
read -r new upgraded < <(apt-get install -s chromium chromium-driver 2>/dev/null |
    awk '/^Inst / { if ($3 ~ /^\[/) u++; else n++ } END { print n + 0, u + 0 }')
echo "install-browser: apt-get installs $new packages (chromium, its driver and their libraries) and upgrades" \
     "$upgraded that they need newer versions of (about a minute or two)"
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y chromium chromium-driver
