#!/usr/bin/env bash
# Install Debian's chromium for the console's browser test (tests/service/console/test_svc_console_browser.py),
# driven by playwright from PyPI pointed at /usr/bin/chromium (playwright never downloads a browser here).
# No-op when it is already installed; without root or apt-get it says why and leaves the test to skip
# (in CI, CI=true, the test fails instead of skipping).
set -uo pipefail
if command -v chromium >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" != "0" ] || ! command -v apt-get >/dev/null 2>&1; then
  echo "install_chromium: chromium not installed and no root apt-get here; the console browser test will skip" >&2
  exit 0
fi
echo "install_chromium: apt-get install chromium" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq >/dev/null && apt-get install -y -qq --no-install-recommends chromium fonts-liberation >/dev/null \
  || echo "install_chromium: apt-get failed; the console browser test cannot run" >&2
exit 0
