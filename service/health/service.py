"""Readiness from memory only: the database monitor's last view and the artefact registry.

Ready means: the database answers (probed in the background; a hung one is reported within
``db_hung_after_s`` + ``db_probe_interval_s``), at least one family is loaded, and no artefact folder
was refused (a refused family is a deployment error an operator must see, even though the other
families keep serving).
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI


def readiness(app: FastAPI) -> dict[str, Any]:
    registry = app.state.registry
    db = app.state.db_monitor.state()
    families = sorted(registry.artefacts)
    refused = sorted(registry.errors)
    return {
        "ready": db.ok and bool(families) and not refused,
        "database": db.detail,
        "families": families,
        "refused_artefacts": refused,
        "artefact_errors": registry.errors,
        "step_records_buffered": app.state.recorder.buffered,
    }
