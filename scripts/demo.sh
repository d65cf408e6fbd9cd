#!/usr/bin/env bash
# The main job from a clean clone: installs into .venv and runs it.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh all,dev
exec .venv/bin/python -m plant demo "$@"
