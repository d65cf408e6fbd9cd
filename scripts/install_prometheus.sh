#!/usr/bin/env bash
# Install Debian's prometheus server for the real-scrape test (tests/docker/test_prometheus.py).
# No-op when it is already installed; without root or apt-get it says why and leaves the test to skip.
set -uo pipefail
if command -v prometheus >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" != "0" ] || ! command -v apt-get >/dev/null 2>&1; then
  echo "install_prometheus: prometheus not installed and no root apt-get here; the Prometheus test will skip" >&2
  exit 0
fi
echo "install_prometheus: apt-get install prometheus" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq >/dev/null && apt-get install -y -qq --no-install-recommends prometheus >/dev/null \
  || echo "install_prometheus: apt-get failed; the Prometheus test will skip" >&2
# Debian's package starts a system-wide server on :9090 where systemd runs; the test starts its own.
exit 0
