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
    family: Mapped[str] = mapped_column(String(64))  # family id, e.g. a@site-x
    title: Mapped[str] = mapped_column(String(200), default="")
    auto_mu: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    created_by: Mapped[str] = mapped_column(String(100))
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    # id of the active spec_revisions row (no FK: avoids a table cycle; kept consistent by the service)
    active_spec_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    # bumped on every activation; processes compare it to notice a spec posted elsewhere
    version: Mapped[int] = mapped_column(Integer, default=0)
    revision_seq: Mapped[int] = mapped_column(Integer, default=0)
    # telemetry mu estimator state (shared by all processes); times are sample times, epoch seconds
    mu_estimate: Mapped[float | None] = mapped_column(Float, nullable=True)
    mu_estimate_time: Mapped[float | None] = mapped_column(Float, nullable=True)
    mu_pending_since: Mapped[float | None] = mapped_column(Float, nullable=True)
    mu_estimate_stderr: Mapped[float | None] = mapped_column(Float, nullable=True)
    # ok | uncertain | outside_envelope | ratio_model (service.telemetry.service.STATUSES)
    mu_estimate_status: Mapped[str | None] = mapped_column(String(32), nullable=True)
    mu_regenerated_at: Mapped[float | None] = mapped_column(Float, nullable=True)  # last telemetry revision
    # arrival clock (wall time, or the zone's newest sample time with staleness_clock=zone) when the
    # pending change was first seen: a change must last in both clocks before it regenerates
    mu_pending_arrival: Mapped[float | None] = mapped_column(Float, nullable=True)
    # the latest whole-mu estimate (service.telemetry.plant_context_estimate, `as_dict`); feeds plant-context
    # inputs
    mu_vector: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    # the safety layer's "policy distrusted" state (shared by all processes; see service.actions.safety)
    policy_distrusted_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    policy_distrust_share: Mapped[float | None] = mapped_column(Float, nullable=True)
    # distrusted: when the policy is retried on probation; trusted with a value: on probation since then
    policy_probation_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    policy_probation_count: Mapped[int] = mapped_column(Integer, default=0)  # failed probations so far
    # IANA time zone of the site: the service derives the time-of-day observations in it
    time_zone: Mapped[str] = mapped_column(String(64), default="UTC")
    # direct: the service writes every setpoint, the airflow included; supervisory: the site's fan loop keeps
    # the airflow and the service writes that loop's setpoint instead (service.actions.integration)
    integration: Mapped[str] = mapped_column(String(16), default="direct")
    # an archived zone serves nothing and keeps only its registry (revisions, events); its id is not reused
    archived_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    archived_by: Mapped[str | None] = mapped_column(String(100), nullable=True)


class ZoneEvent(Base):
    """An audited change of a zone outside its spec revisions (e.g. archiving and its telemetry purge)."""

    __tablename__ = "zone_events"
    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    zone_id: Mapped[str] = mapped_column(String(64), index=True)
    kind: Mapped[str] = mapped_column(String(32))  # archived
    actor: Mapped[str] = mapped_column(String(100))
    reason: Mapped[str] = mapped_column(Text, default="")
    at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    detail: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)


class Policy(Base):
    """A generated main policy; the id is content-addressed (artefact hash + weights hash)."""

    __tablename__ = "policies"
    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    family: Mapped[str] = mapped_column(String(64))  # family id, e.g. a@site-x
    artefact_version: Mapped[str] = mapped_column(String(100))
    artefact_hash: Mapped[str] = mapped_column(String(64))
    weights_hash: Mapped[str] = mapped_column(String(64))
    n_params: Mapped[int] = mapped_column(Integer)
    mu: Mapped[dict[str, float]] = mapped_column(JSON)
    psi: Mapped[dict[str, float]] = mapped_column(JSON)
    generation_us: Mapped[float] = mapped_column(Float)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class SpecRevision(Base):
    """An immutable spec revision of a zone: (mu, psi), who, when, why, and the policy it generated."""

    __tablename__ = "spec_revisions"
    __table_args__ = (UniqueConstraint("zone_id", "revision", name="uq_spec_revisions_zone_revision"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    zone_id: Mapped[str] = mapped_column(ForeignKey("zones.id", ondelete="CASCADE"), index=True)
    revision: Mapped[int] = mapped_column(Integer)
    family: Mapped[str] = mapped_column(String(64))  # family id, e.g. a@site-x
    mu: Mapped[dict[str, float]] = mapped_column(JSON)
    psi: Mapped[dict[str, float]] = mapped_column(JSON)
    source: Mapped[str] = mapped_column(String(16))  # operator | telemetry
    actor: Mapped[str] = mapped_column(String(100))
    reason: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    extrapolated: Mapped[bool] = mapped_column(Boolean, default=False)
    envelope_violations: Mapped[list[str]] = mapped_column(JSON, default=list)
    policy_id: Mapped[str] = mapped_column(ForeignKey("policies.id"))
    generation_us: Mapped[float] = mapped_column(Float)
    # the per-zone revision number a rollback re-activated (its mu/psi were copied from it), else null
    rollback_of: Mapped[int | None] = mapped_column(Integer, nullable=True)


class TelemetryAggregate(Base):
    """Telemetry of one zone summed per time bucket (sample time); feeds the mu estimator."""

    __tablename__ = "telemetry_aggregates"
    __table_args__ = (UniqueConstraint("zone_id", "bucket_start", name="uq_telemetry_aggregates_bucket"),)
    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    zone_id: Mapped[str] = mapped_column(ForeignKey("zones.id", ondelete="CASCADE"))
    bucket_start: Mapped[float] = mapped_column(Float)  # epoch seconds, multiple of the bucket width
    n: Mapped[int] = mapped_column(Integer, default=0)
    it_power_sum: Mapped[float] = mapped_column(Float, default=0.0)  # kW
    it_power_min: Mapped[float] = mapped_column(Float)
    it_power_max: Mapped[float] = mapped_column(Float)
    utilisation_sum: Mapped[float] = mapped_column(Float, default=0.0)
    per_unit_power_sum: Mapped[float] = mapped_column(Float, default=0.0)  # sum of P_idle + dP u (kW)
    extra_sums: Mapped[dict[str, float]] = mapped_column(JSON, default=dict)
    # the heat-balance sums (service.telemetry.plant_context_estimate) over the samples with the served
    # airflow f and the zone, supply and outdoor temperatures
    coil_n: Mapped[int] = mapped_column(Integer, default=0)
    coil_time_offset_sum: Mapped[float] = mapped_column(Float, default=0.0)  # s
    coil_it_power_sum: Mapped[float] = mapped_column(Float, default=0.0)  # kW
    coil_heat_sum: Mapped[float] = mapped_column(Float, default=0.0)  # f (T_z - T_s)
    coil_fan_sum: Mapped[float] = mapped_column(Float, default=0.0)  # f^3
    coil_envelope_sum: Mapped[float] = mapped_column(Float, default=0.0)  # T_out - T_z
    coil_zone_temperature_sum: Mapped[float] = mapped_column(Float, default=0.0)
    # the CRAC fan's measured power (`crac_fan_power`, kW) over those samples that carried it (migration 0009)
    coil_fan_power_n: Mapped[int] = mapped_column(Integer, default=0)
    coil_fan_power_sum: Mapped[float] = mapped_column(Float, default=0.0)  # kW
    updated_at: Mapped[float] = mapped_column(Float)  # server wall clock, epoch seconds


class ActionStep(Base):
    """One served control step (written in batches off the hot path), enough for SLA reporting."""

    __tablename__ = "action_steps"
    __table_args__ = (
        Index("ix_action_steps_zone_id_id", "zone_id", "id"),
        # one record per (zone, step time): a retried step is recorded once, by any replica (0010)
        Index("uq_action_steps_zone_id_t", "zone_id", "t", unique=True),
    )
    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    zone_id: Mapped[str] = mapped_column(String(64))  # no FK: written in batches off the hot path
    t: Mapped[float] = mapped_column(Float)  # control-step time, epoch seconds
    received_at: Mapped[float] = mapped_column(Float)
    spec_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    policy_id: Mapped[str | None] = mapped_column(String(32), nullable=True)
    mode: Mapped[str] = mapped_column(String(16))  # policy | fallback
    reasons: Mapped[str] = mapped_column(String(400), default="")
    temperature_violation: Mapped[float | None] = mapped_column(Float, nullable=True)  # C
    humidity_violation: Mapped[float | None] = mapped_column(Float, nullable=True)  # %RH
    observation: Mapped[dict[str, Any]] = mapped_column(JSON)
    action: Mapped[dict[str, float]] = mapped_column(JSON)
    compute_us: Mapped[float] = mapped_column(Float)
    # the request's meters (hvac_power kW, water L over the step) for the KPIs; null when none were sent
    meters: Mapped[dict[str, float] | None] = mapped_column(JSON, nullable=True)
    valid_until: Mapped[float | None] = mapped_column(Float, nullable=True)  # epoch s, the setpoints' expiry
    overrides: Mapped[str] = mapped_column(String(400), default="")  # kind:action of each override


class PolicyTrustEvent(Base):
    """The registry of a zone's policy trust: distrusted by the safety layer, re-enabled by whom and why."""

    __tablename__ = "policy_trust_events"
    __table_args__ = (Index("ix_policy_trust_events_zone_id_id", "zone_id", "id"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    zone_id: Mapped[str] = mapped_column(ForeignKey("zones.id", ondelete="CASCADE"))
    # distrusted | probation | restored | re_enabled | cleared_by_spec
    event: Mapped[str] = mapped_column(String(16))
    actor: Mapped[str] = mapped_column(String(100))
    reason: Mapped[str] = mapped_column(Text, default="")
    fallback_share: Mapped[float | None] = mapped_column(Float, nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
