#!/usr/bin/env bash
# Install Debian's chromium for the headless-browser test of the HTML export
# (tests/test_viz.py), unless /usr/bin/chromium is already there. Called by
# .ci/run; needs root (or sudo) for apt-get.
set -euo pipefail
if [ -x /usr/bin/chromium ]; then
  echo "install-browser: /usr/bin/chromium already installed"
  exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  SUDO="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
$SUDO apt-get install -y chromium
/usr/bin/chromium --version 2>/dev/null | tail -n 1 || true
