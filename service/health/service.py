from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from sqlalchemy import text


def readiness(app: FastAPI) -> dict[str, Any]:
    registry = app.state.registry
    try:
        with app.state.engine.connect() as conn:
            conn.execute(text("SELECT 1"))
        db = "ok"
    except Exception as exc:  # any driver error means "not ready"
        db = f"unreachable: {type(exc).__name__}"
    families = sorted(registry.artefacts)
    return {
        "ready": db == "ok" and bool(families),
        "database": db,
        "families": families,
        "artefact_errors": registry.errors,
    }
