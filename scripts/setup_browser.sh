#!/usr/bin/env bash
# The browser the report's browser test drives (Playwright on Debian's chromium package; no
# Playwright-downloaded browser). Installs it when missing and this runs as root (as CI does);
# otherwise says in one line what to install.
set -euo pipefail
if command -v chromium >/dev/null; then
  exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "setup: installing Debian's chromium for the report's browser test (one-time, ~1 min)"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
else
  echo "setup: tests/test_experiment.py's browser test needs chromium: sudo apt-get install chromium" >&2
fi
