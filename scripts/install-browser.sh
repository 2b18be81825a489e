#!/usr/bin/env bash
# Installs Debian's Chromium (and its driver) for tests/test_report_browser.py, which opens
# report.html in a headless browser. Does nothing if /usr/bin/chromium is already there.
set -euo pipefail
if [ -x /usr/bin/chromium ]; then
    exit 0
fi
sudo=""
if [ "$(id -u)" -ne 0 ]; then
    sudo="sudo"
fi
$sudo apt-get update
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y chromium chromium-driver
