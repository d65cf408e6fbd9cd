"""SQL of the actions domain: batched step-record inserts, step-record reads, the distrust write."""

from __future__ import annotations

from typing import Any, cast

import orjson
from sqlalchemy import Connection, Engine, Table, insert, select, update
from sqlalchemy.orm import Session

from service.db.models import ActionStep, PolicyTrustEvent, Zone, utcnow

_ZONES = cast(Table, Zone.__table__)
_IN_CHUNK = 500


# the step-record columns, in the order of the insert's parameters; JSON columns are encoded by orjson here
# (the recorder's thread shares the GIL with the event loop: SQLAlchemy's per-row bind processing and the
# standard library's JSON cost ~4x more per row)
_COLUMNS = ("zone_id", "t", "received_at", "spec_id", "policy_id", "mode", "reasons", "overrides",
            "temperature_violation", "humidity_violation", "observation", "action", "compute_us", "meters",
            "valid_until")  # fmt: skip
_JSON = frozenset({"observation", "action", "meters"})


def _insert_once_sql(dialect: str, paramstyle: str) -> str:
    """INSERT that skips a step already recorded (the unique (zone_id, t): a retry served by another
    replica, or a write retried after its commit was lost)."""
    mark = "?" if paramstyle == "qmark" else "%s"
    values = ", ".join(
        f"CAST({mark} AS JSON)" if c in _JSON and dialect == "postgresql" else mark for c in _COLUMNS
    )
    return f"INSERT INTO action_steps ({', '.join(_COLUMNS)}) VALUES ({values}) ON CONFLICT (zone_id, t) DO NOTHING"


def _json(value: Any) -> str | None:
    """A JSON column's text (numpy scalars as numbers; non-finite floats as null, which the action path's
    records never hold: it keeps only finite readings)."""
    return None if value is None else orjson.dumps(value, option=orjson.OPT_SERIALIZE_NUMPY).decode()


def _params(row: dict[str, Any]) -> tuple[Any, ...]:
    return tuple(_json(row[c]) if c in _JSON else row[c] for c in _COLUMNS)


def _live_zones(conn: Connection, zone_ids: list[str]) -> set[str]:
    """Which of these zones are live, locked against a concurrent archive until this transaction ends
    (PostgreSQL: FOR SHARE waits for an archive in flight and then sees it; SQLite: the write lock is held)."""
    live: set[str] = set()
    for i in range(0, len(zone_ids), _IN_CHUNK):
        q = select(_ZONES.c.id).where(
            _ZONES.c.id.in_(zone_ids[i : i + _IN_CHUNK]), _ZONES.c.archived_at.is_(None)
        )
        if conn.dialect.name == "postgresql":
            q = q.with_for_update(read=True)
        live.update(conn.execute(q).scalars())
    return live


def insert_steps(engine: Engine, rows: list[dict[str, Any]]) -> int:
    """Insert step records, in one transaction that first checks their zones are live: a record of a zone
    archived meanwhile (by any replica) is dropped, so none lands after the archive's purge; a step already
    recorded is skipped. Returns how many rows were offered for insert (live zones)."""
    ids = sorted({r["zone_id"] for r in rows})
    with engine.begin() as conn:
        if conn.dialect.name == "sqlite":
            conn.exec_driver_sql("BEGIN IMMEDIATE")  # the write lock before the check, not at the insert
        live = _live_zones(conn, ids)
        keep = rows if len(live) == len(ids) else [r for r in rows if r["zone_id"] in live]
        if keep:
            sql = _insert_once_sql(conn.dialect.name, conn.dialect.paramstyle)
            conn.exec_driver_sql(sql, [_params(r) for r in keep])
    return len(keep)


def steps(
    session: Session, zone_id: str, t_from: float | None, t_to: float | None, after_id: int | None, limit: int
) -> list[ActionStep]:
    """A zone's step records in insertion order, filtered by step time, after a cursor id."""
    q = select(ActionStep).where(ActionStep.zone_id == zone_id)
    if t_from is not None:
        q = q.where(ActionStep.t >= t_from)
    if t_to is not None:
        q = q.where(ActionStep.t <= t_to)
    if after_id is not None:
        q = q.where(ActionStep.id > after_id)
    return list(session.scalars(q.order_by(ActionStep.id).limit(limit)))


def served_between(
    session: Session, zone_id: str, t0: float, t1: float
) -> list[tuple[float, dict[str, float]]]:
    """(step time, served setpoints) of a zone's stored steps with t0 <= t <= t1, in time order."""
    q = (
        select(ActionStep.t, ActionStep.action)
        .where(ActionStep.zone_id == zone_id, ActionStep.t >= t0, ActionStep.t <= t1)
        .order_by(ActionStep.t)
    )
    return [(float(t), dict(a or {})) for t, a in session.execute(q)]


def mark_distrusted(engine: Engine, zone_id: str, version: int, share: float, reason: str) -> bool:
    """Set the zone's distrust flag unless the zone changed since ``version`` (a re-enable or a new
    revision won the race) or it is already set; records the event. True when it was set."""
    now = utcnow()
    with engine.begin() as conn:
        res = conn.execute(
            update(Zone)
            .where(Zone.id == zone_id, Zone.version == version, Zone.policy_distrusted_at.is_(None))
            .values(policy_distrusted_at=now, policy_distrust_share=share, version=Zone.version + 1)
        )
        if res.rowcount == 0:
            return False
        conn.execute(
            insert(PolicyTrustEvent).values(
                zone_id=zone_id,
                event="distrusted",
                actor="safety-layer",
                reason=reason,
                fallback_share=share,
                created_at=now,
            )
        )
    return True
