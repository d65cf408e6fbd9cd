"""SQL of the actions domain: batched step-record inserts, step-record reads, the trust-change write."""

from __future__ import annotations

import contextlib
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any, cast

import orjson
from sqlalchemy import Connection, Engine, Table, func, insert, select, update
from sqlalchemy.orm import Session

from service.db.models import ActionStep, PolicyTrustEvent, Zone, utcnow

if TYPE_CHECKING:
    from service.actions.safety.trust import TrustChange
    from service.db.write_gate import WriteGate


_ZONES = cast(Table, Zone.__table__)
_IN_CHUNK = 500


# the step-record columns (the keys of a record as the action path queues it)
_COLUMNS = ("zone_id", "t", "received_at", "spec_id", "policy_id", "mode", "reasons", "overrides",
            "temperature_violation", "humidity_violation", "observation", "action", "compute_us", "meters",
            "valid_until")  # fmt: skip
_NAMES = ", ".join(_COLUMNS)
_JSON = frozenset({"observation", "action", "meters"})
# The recorder's thread shares the GIL with the event loop; per-row work in Python (SQLAlchemy's bind
# processing, the standard library's JSON) and a driver's executemany, which releases and re-takes the GIL
# around every row, cost 30-45 us of GIL per record under batch load. So a batch is encoded with orjson
# before the write lock is taken and written in few statements: PostgreSQL gets the records as one JSON
# array (json_populate_recordset: 2-4 us of thread CPU per row, the unpacking is the server's), SQLite
# multi-row VALUES of up to 500 rows (its own JSON unpacking costs ~4x more CPU per row than binding).
# A step already recorded (the unique (zone_id, t): a retry served by another replica, a write retried
# after its commit was lost) is skipped.
_PG_INSERT = (
    f"INSERT INTO action_steps ({_NAMES}) SELECT {_NAMES} "
    "FROM json_populate_recordset(NULL::action_steps, CAST(%s AS JSON)) ON CONFLICT (zone_id, t) DO NOTHING"
)
_SQLITE_ROWS = 500  # 7,500 parameters per statement (SQLite allows 32,766)
_SQLITE_ROW = "(" + ", ".join("?" for _ in _COLUMNS) + ")"


def _sqlite_insert(rows: int) -> str:
    values = ", ".join([_SQLITE_ROW] * rows)
    return f"INSERT INTO action_steps ({_NAMES}) VALUES {values} ON CONFLICT (zone_id, t) DO NOTHING"


def _json(value: Any) -> str | None:
    return None if value is None else orjson.dumps(value, option=orjson.OPT_SERIALIZE_NUMPY).decode()


def _sqlite_params(rows: list[dict[str, Any]]) -> list[Any]:
    """The rows' values, flat in column order, JSON columns as text."""
    return [_json(r[c]) if c in _JSON else r[c] for r in rows for c in _COLUMNS]


def _records_json(rows: list[dict[str, Any]]) -> str:
    """The records as one JSON array (numpy scalars as numbers; the action path keeps only finite
    readings, so no NaN is written as null)."""
    return orjson.dumps(rows, option=orjson.OPT_SERIALIZE_NUMPY).decode()


def _live_zones(conn: Connection, zone_ids: list[str]) -> set[str]:
    """Which of these zones are live, locked against a concurrent archive until this transaction ends
    (PostgreSQL: FOR SHARE waits for an archive in flight and then sees it; SQLite: the write lock is held).

    On SQLite each fetched row is a driver step that gives the GIL away and waits to take it back (up to
    the 5 ms switch interval while the event loop is busy: 1,000 zones once cost the recorder seconds under
    the write lock, and every spec post waited behind it). So a chunk is first counted in one step, and its
    rows are fetched only when some zone is not live (an archive, rare)."""
    live: set[str] = set()
    pg = conn.dialect.name == "postgresql"
    for i in range(0, len(zone_ids), _IN_CHUNK):
        chunk = zone_ids[i : i + _IN_CHUNK]
        where = (_ZONES.c.id.in_(chunk), _ZONES.c.archived_at.is_(None))
        if not pg and conn.execute(
            select(func.count()).select_from(_ZONES).where(*where)
        ).scalar_one() == len(chunk):
            live.update(chunk)
            continue
        q = select(_ZONES.c.id).where(*where)
        if pg:
            q = q.with_for_update(read=True)
        live.update(conn.execute(q).scalars().all())
    return live


def insert_steps(engine: Engine, rows: list[dict[str, Any]], gate: WriteGate | None = None) -> int:
    """Insert step records, in one transaction that first checks their zones are live: a record of a zone
    archived meanwhile (by any replica) is dropped, so none lands after the archive's purge; a step already
    recorded is skipped. Returns how many rows were offered for insert (live zones). The records are encoded
    before the write lock is taken, so the lock is held for the database's work only; on SQLite ``gate`` is
    held from the lock to the commit, so a writer of this process waiting for it starts the moment it is free
    (:mod:`service.db.write_gate`)."""
    ids = sorted({r["zone_id"] for r in rows})
    pg = engine.dialect.name == "postgresql"
    params = (
        [] if pg else [_sqlite_params(rows[i : i + _SQLITE_ROWS]) for i in range(0, len(rows), _SQLITE_ROWS)]
    )
    # the gate (entered first, left last) is released after engine.begin() has committed
    with contextlib.ExitStack() as gated, engine.begin() as conn:
        if not pg:
            conn.exec_driver_sql("BEGIN IMMEDIATE")  # the write lock before the check, not at the insert
            if gate is not None:
                gated.enter_context(gate.held())
        rows = _insert_live(conn, pg, ids, rows, params)
    return len(rows)


def _insert_live(
    conn: Connection, pg: bool, ids: list[str], rows: list[dict[str, Any]], params: list[list[Any]]
) -> list[dict[str, Any]]:
    """The rows of live zones inserted in ``conn``'s transaction; returns them."""
    live = _live_zones(conn, ids)
    if len(live) < len(ids):
        rows = [r for r in rows if r["zone_id"] in live]
        if not pg:  # an archive met this write (rare): encode the live rows again
            params = [_sqlite_params(rows[i : i + _SQLITE_ROWS]) for i in range(0, len(rows), _SQLITE_ROWS)]
    if rows and pg:
        conn.exec_driver_sql(_PG_INSERT, (_records_json(rows),))
    for chunk in params:
        conn.exec_driver_sql(_sqlite_insert(len(chunk) // len(_COLUMNS)), tuple(chunk))
    return rows


def steps(
    session: Session, zone_id: str, t_from: float | None, t_to: float | None, after_id: int | None, limit: int
) -> list[ActionStep]:
    """A zone's step records in insertion order, filtered by step time to the half-open window
    [t_from, t_to) (tiled windows, a day midnight to midnight, count each step once), after a cursor id."""
    q = select(ActionStep).where(ActionStep.zone_id == zone_id)
    if t_from is not None:
        q = q.where(ActionStep.t >= t_from)
    if t_to is not None:
        q = q.where(ActionStep.t < t_to)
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


def apply_trust_change(engine: Engine, zone_id: str, version: int, change: TrustChange, reason: str) -> bool:
    """Write a trust change of the safety layer (:class:`service.actions.safety.distrust.TrustChange`) to
    the zone row unless the zone changed since ``version`` (a re-enable or a new revision won the race);
    records the event. True when it was written."""
    now = utcnow()
    at = None if change.probation_at is None else datetime.fromtimestamp(change.probation_at, UTC)
    values: dict[str, Any] = {"policy_probation_at": at, "policy_probation_count": change.probation_count}
    if change.event == "distrusted":
        values.update(
            policy_distrusted_at=datetime.fromtimestamp(change.at, UTC), policy_distrust_share=change.share
        )
    else:  # probation (the policy serves again) or restored
        values.update(policy_distrusted_at=None, policy_distrust_share=None)
    with engine.begin() as conn:
        res = conn.execute(
            update(Zone)
            .where(Zone.id == zone_id, Zone.version == version)
            .values(**values, version=Zone.version + 1)
        )
        if res.rowcount == 0:
            return False
        conn.execute(
            insert(PolicyTrustEvent).values(
                zone_id=zone_id,
                event=str(change.event),
                actor="safety-layer",
                reason=reason,
                fallback_share=change.share,
                created_at=now,
            )
        )
    return True
