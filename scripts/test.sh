#!/usr/bin/env bash
# The whole test suite from a clean clone: installs into .venv, lints, runs pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh all,dev,distributed
bash scripts/install_prometheus.sh
bash scripts/install_chromium.sh
.venv/bin/ruff check .
.venv/bin/ruff format --check .
# type checker (config: [tool.mypy] in pyproject.toml): the four packages, each one clean
.venv/bin/mypy offline service policy_artefact plant
exec .venv/bin/python -m pytest "$@"
