"""Reading back a zone's step records (for charts and reports)."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy.orm import Session

from service.actions import repository as repo
from service.db.models import ActionStep
from service.errors import InvalidInputError, NotFoundError
from service.zones import repository as zones_repo


def step_view(step: ActionStep) -> dict[str, Any]:
    return {
        "id": step.id,
        "t": step.t,
        "time": datetime.fromtimestamp(step.t, UTC),
        "mode": step.mode,
        "fallback_reasons": [r for r in step.reasons.split(",") if r],
        "spec_id": step.spec_id,
        "policy_id": step.policy_id,
        "temperature_violation": step.temperature_violation,
        "humidity_violation": step.humidity_violation,
        "observation": step.observation,
        "setpoints": step.action,
        "compute_us": step.compute_us,
    }


def _epoch(t: datetime | None) -> float | None:
    """Epoch seconds; a time without a zone is read as UTC (the service's clock)."""
    if t is None:
        return None
    return (t if t.tzinfo is not None else t.replace(tzinfo=UTC)).timestamp()


def history(
    session: Session,
    zone_id: str,
    t_from: datetime | None,
    t_to: datetime | None,
    after: int | None,
    limit: int,
) -> dict[str, Any]:
    if zones_repo.get(session, zone_id) is None:
        raise NotFoundError(f"zone {zone_id!r} does not exist", "zone_id")
    lo, hi = _epoch(t_from), _epoch(t_to)
    if lo is not None and hi is not None and hi < lo:
        raise InvalidInputError("to: must not be before from", "to")
    rows = repo.steps(session, zone_id, lo, hi, after, limit)
    return {
        "zone_id": zone_id,
        "steps": [step_view(s) for s in rows],
        "next_after": rows[-1].id if len(rows) == limit else None,
    }
