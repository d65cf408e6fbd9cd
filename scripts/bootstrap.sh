#!/usr/bin/env bash
# Create (or reuse) .venv and install the project with the given extras. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
extras="${1:-all,dev}"
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
stamp=".venv/.dcopilot-installed-$(cat pyproject.toml | sha256sum | cut -c1-16)-${extras//,/_}"
if [ ! -f "$stamp" ]; then
  .venv/bin/python -m pip install -q --upgrade pip
  # torch (offline/all extras only; serving needs none) first, pinned: pip takes the local CPU wheel and
  # never a CUDA build.
  case ",${extras}," in
    *,offline,* | *,all,*) .venv/bin/python -m pip install -q "torch==2.13.0" ;;
  esac
  .venv/bin/python -m pip install -q -e ".[${extras}]"
  touch "$stamp"
fi
