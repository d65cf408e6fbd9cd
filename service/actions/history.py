"""Reading back a zone's step records (for charts and reports)."""

from __future__ import annotations

import csv
import io
from typing import Any

from sqlalchemy.orm import Session

from service.actions import repository as repo
from service.db.models import ActionStep
from service.errors import InvalidInputError
from service.timestamps import to_datetime
from service.zones.service import live_zone


def step_view(step: ActionStep) -> dict[str, Any]:
    return {
        "id": step.id,
        "t": step.t,
        "time": to_datetime(step.t),
        "mode": step.mode,
        "fallback_reasons": [r for r in step.reasons.split(",") if r],
        "spec_id": step.spec_id,
        "policy_id": step.policy_id,
        "temperature_violation": step.temperature_violation,
        "humidity_violation": step.humidity_violation,
        "observation": step.observation,
        "setpoints": step.action,
        "compute_us": step.compute_us,
        "meters": step.meters,
        "valid_until": step.valid_until,
    }


def epoch_window(t_from: float | None, t_to: float | None) -> tuple[float | None, float | None]:
    """The half-open [from, to) window in epoch seconds (query times are :data:`service.timestamps.QueryTimestamp`);
    `to` before `from` is an error."""
    if t_from is not None and t_to is not None and t_to < t_from:
        raise InvalidInputError("to: must not be before from", "to")
    return t_from, t_to


def history(
    session: Session,
    zone_id: str,
    t_from: float | None,
    t_to: float | None,
    after: int | None,
    limit: int,
) -> dict[str, Any]:
    live_zone(session, zone_id)
    lo, hi = epoch_window(t_from, t_to)
    rows = repo.steps(session, zone_id, lo, hi, after, limit)
    return {
        "zone_id": zone_id,
        "steps": [step_view(s) for s in rows],
        "next_after": rows[-1].id if len(rows) == limit else None,
    }


def history_csv(page: dict[str, Any], obs_names: list[str], action_names: list[str]) -> str:
    """One page of history as CSV: one row per step, readings as `obs_<name>`, setpoints as `sp_<name>`
    (family order), meters as `meter_<name>`; the next page's cursor in the `X-Next-After` header."""
    out = io.StringIO()
    head = ["id", "t", "time", "mode", "fallback_reasons", "spec_id", "policy_id", "temperature_violation",
            "humidity_violation", "valid_until", "compute_us"]  # fmt: skip
    meters = ["hvac_power", "water"]
    w = csv.writer(out, lineterminator="\n")
    w.writerow(head + [f"obs_{n}" for n in obs_names] + [f"sp_{n}" for n in action_names]
               + [f"meter_{n}" for n in meters])  # fmt: skip
    cell = lambda v: "" if v is None else v  # noqa: E731
    for s in page["steps"]:
        row = [s["id"], s["t"], s["time"].isoformat() if s["time"] else "", s["mode"], ";".join(s["fallback_reasons"]), s["spec_id"],
               s["policy_id"], s["temperature_violation"], s["humidity_violation"], s["valid_until"],
               s["compute_us"]]  # fmt: skip
        row += [s["observation"].get(n) for n in obs_names] + [s["setpoints"].get(n) for n in action_names]
        row += [(s["meters"] or {}).get(n) for n in meters]
        w.writerow([cell(v) for v in row])
    return out.getvalue()
