"""Readiness from memory only: the database monitor's last view and the artefact registry.

Ready means: the database answers (probed in the background; a hung one is reported within
``db_hung_after_s`` + ``db_probe_interval_s``), at least one family is loaded, and no artefact folder
was refused (a refused family is a deployment error an operator must see, even though the other
families keep serving).
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI


def not_ready_reasons(
    db_ok: bool, db_detail: str, families: list[str], refused: list[str], models: str
) -> list[str]:
    """One sentence per reason the service is not ready, saying what to do; empty when ready."""
    reasons = []
    if not db_ok:
        reasons.append(f"the database does not answer: {db_detail}")
    if not families:
        reasons.append(
            f"no artefact is loaded: DCOPILOT_MODELS_DIR ({models}) holds no servable artefact folder "
            "(one folder per family with a manifest.json, pinned in artefact-pins.json)"
        )
    if refused:
        reasons.append(f"artefact folder(s) refused: {', '.join(refused)} (artefact_errors says why)")
    return reasons


def readiness(app: FastAPI) -> dict[str, Any]:
    registry = app.state.registry
    db = app.state.db_monitor.state()
    families = sorted(registry.artefacts)
    refused = sorted(registry.errors)
    models = str(app.state.settings.models_dir)
    reasons = not_ready_reasons(db.ok, db.detail, families, refused, models)
    return {
        "ready": not reasons,
        "reasons": reasons,
        "database": db.detail,
        "families": families,
        "refused_artefacts": refused,
        "artefact_errors": registry.errors,
        "step_records_buffered": app.state.recorder.buffered,
    }
