"""Shared fixtures."""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault(
    "NUMBA_CACHE_DIR", os.path.join(os.path.dirname(__file__), "..", ".venv", "numba-cache")
)
# Helper modules shared by several test folders (artefact_fixtures); tests use --import-mode=importlib.
sys.path.insert(0, str(Path(__file__).resolve().parent))
