"""SQLAlchemy 2 ORM models. The schema is created by the Alembic migrations, never by ``create_all``."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column
from sqlalchemy.types import TypeDecorator

NAMING = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}

BigId = BigInteger().with_variant(Integer, "sqlite")  # SQLite autoincrements INTEGER PRIMARY KEY only


class UTCDateTime(TypeDecorator):
    """Timezone-aware UTC datetimes on every backend (SQLite stores them naive)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=UTC)
        return value

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=UTC)
        return value.astimezone(UTC) if value is not None else None


def utcnow() -> datetime:
    return datetime.now(UTC)


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING)


class ApiKey(Base):
    __tablename__ = "api_keys"
    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    name: Mapped[str] = mapped_column(String(100))
    role: Mapped[str] = mapped_column(String(20))
    key_hash: Mapped[str] = mapped_column(String(64), unique=True)
    key_prefix: Mapped[str] = mapped_column(String(16))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    revoked_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)


class Zone(Base):
    __tablename__ = "zones"
    id: Mapped[str] = mapped_column(String(64), primary_key=True)
    family: Mapped[str] = mapped_column(String(32))
    title: Mapped[str] = mapped_column(String(200), default="")
    auto_mu: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    created_by: Mapped[str] = mapped_column(String(100))
    # id of the active spec_revisions row (no FK: avoids a table cycle; kept consistent by the service)
    active_revision_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    # bumped on every activation; processes compare it to notice a spec posted elsewhere
    version: Mapped[int] = mapped_column(Integer, default=0)
    revision_seq: Mapped[int] = mapped_column(Integer, default=0)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    # telemetry mu estimator state (shared by all processes)
    mu_estimate: Mapped[float | None] = mapped_column(Float, nullable=True)
    mu_estimate_time: Mapped[float | None] = mapped_column(Float, nullable=True)
    mu_pending_since: Mapped[float | None] = mapped_column(Float, nullable=True)


class SpecRevision(Base):
    __tablename__ = "spec_revisions"
    __table_args__ = (UniqueConstraint("zone_id", "revision", name="uq_spec_revisions_zone_revision"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    zone_id: Mapped[str] = mapped_column(ForeignKey("zones.id", ondelete="CASCADE"), index=True)
    revision: Mapped[int] = mapped_column(Integer)
    mu: Mapped[dict[str, float]] = mapped_column(JSON)
    psi: Mapped[dict[str, float]] = mapped_column(JSON)
    source: Mapped[str] = mapped_column(String(16))
    actor: Mapped[str] = mapped_column(String(100))
    reason: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    extrapolated: Mapped[bool] = mapped_column(Boolean, default=False)
    envelope_violations: Mapped[list[str]] = mapped_column(JSON, default=list)
    artefact_version: Mapped[str] = mapped_column(String(100))
    artefact_hash: Mapped[str] = mapped_column(String(64))
    policy_id: Mapped[str] = mapped_column(String(32))
    generation_ms: Mapped[float] = mapped_column(Float)


class TelemetrySample(Base):
    __tablename__ = "telemetry_samples"
    __table_args__ = (Index("ix_telemetry_samples_zone_t", "zone_id", "t"),)
    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    zone_id: Mapped[str] = mapped_column(ForeignKey("zones.id", ondelete="CASCADE"))
    t: Mapped[float] = mapped_column(Float)  # sample time, epoch seconds (may be a simulated clock)
    it_power: Mapped[float] = mapped_column(Float)  # kW
    workload_utilisation: Mapped[float] = mapped_column(Float)
    extra: Mapped[dict[str, float] | None] = mapped_column(JSON, nullable=True)
    received_at: Mapped[float] = mapped_column(Float)  # server wall clock, epoch seconds


class ActionStep(Base):
    __tablename__ = "action_steps"
    __table_args__ = (Index("ix_action_steps_zone_id_id", "zone_id", "id"),)
    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    zone_id: Mapped[str] = mapped_column(String(64))  # no FK: written in batches off the hot path
    t: Mapped[float] = mapped_column(Float)  # control-step time, epoch seconds
    received_at: Mapped[float] = mapped_column(Float)
    revision: Mapped[int | None] = mapped_column(Integer, nullable=True)
    policy_id: Mapped[str | None] = mapped_column(String(32), nullable=True)
    mode: Mapped[str] = mapped_column(String(16))
    reasons: Mapped[str] = mapped_column(String(400), default="")
    observation: Mapped[dict[str, Any]] = mapped_column(JSON)
    action: Mapped[dict[str, float]] = mapped_column(JSON)
    overrides: Mapped[list[Any]] = mapped_column(JSON, default=list)
    compute_us: Mapped[float] = mapped_column(Float)
