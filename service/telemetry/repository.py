"""SQL of the telemetry domain: per-bucket aggregates."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from service.db.models import TelemetryAggregate


def buckets_between(session: Session, zone_id: str, t0: float, t1: float) -> dict[float, TelemetryAggregate]:
    q = select(TelemetryAggregate).where(
        TelemetryAggregate.zone_id == zone_id,
        TelemetryAggregate.bucket_start >= t0,
        TelemetryAggregate.bucket_start <= t1,
    )
    return {row.bucket_start: row for row in session.scalars(q)}


def add(session: Session, row: TelemetryAggregate) -> None:
    session.add(row)
