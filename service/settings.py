"""All service configuration in one pydantic-settings class (environment prefix ``DCOPILOT_``)."""

from __future__ import annotations

import re
from dataclasses import replace
from functools import cached_property
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from policy_artefact.fallback_law import FallbackTuning
from policy_artefact.plant_mu import SPECIFIC_FAN_HEAT, SPECIFIC_FAN_HEAT_SPREAD

ROLES = ("viewer", "integrator", "operator", "admin")
_KEY_NAME = re.compile(r"[A-Za-z0-9._-]{1,32}")
_LAW = FallbackTuning()  # the fallback law's defaults: the fallback_* settings below start from them
# the law's constants a deployment may set (DCOPILOT_FALLBACK_<NAME>); the rest keep the law's defaults
FALLBACK_TUNABLE = (
    "gain",
    "damping",
    "max_supply_step_c",
    "target_offset_c",
    "cooling_fade_start_c",
    "airflow_floor",
    "humidity_gain",
    "humidity_damping",
    "humidity_target_offset_rh",
)


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="DCOPILOT_", extra="ignore")

    # storage ---------------------------------------------------------------------------------------------
    database_url: str = Field(
        "sqlite:///dcopilot.db", description="SQLAlchemy URL (SQLite file or PostgreSQL)"
    )
    models_dir: Path = Field(Path("models"), description="folder with one artefact folder per family")
    artefact_pins: Path | None = Field(
        None,
        description="pin file of trusted artefacts (family -> sha256 of manifest.json); default: "
        "<models_dir>/artefact-pins.json. Keep it outside a writable models volume",
    )
    artefact_verify: Literal["pinned", "off"] = Field(
        "pinned", description="serve only pinned artefacts ('off': development only, no authentication)"
    )
    migrate_on_startup: bool = Field(True, description="run the Alembic migrations when the app starts")
    db_connect_timeout_s: float = Field(
        2.0, gt=0, description="database connect timeout (PostgreSQL connect_timeout, pool wait)"
    )
    db_statement_timeout_s: float = Field(
        5.0, gt=0, description="PostgreSQL statement_timeout; SQLite busy timeout"
    )
    db_probe_interval_s: float = Field(
        1.0,
        gt=0,
        description="how often a background thread checks that the database answers (at least every "
        "POLICY_CACHE_TTL_S)",
    )
    db_hung_after_s: float = Field(
        2.0, gt=0, description="a database probe or write in flight this long marks the database hung"
    )
    retry_after_s: int = Field(5, ge=1, description="Retry-After of a 503 while the database is unreachable")

    # serving ---------------------------------------------------------------------------------------------
    host: str = Field("127.0.0.1", description="serve --host default")
    port: int = Field(8000, description="serve --port default")
    access_log: bool = Field(True, description="uvicorn access log")
    log_format: Literal["text", "json"] = Field(
        "text",
        description="log lines (the service's, uvicorn's and the access log, each with a UTC timestamp): "
        "'text', or 'json' (JSON lines: time, level, logger, message and an audit line's fields)",
    )
    max_body_bytes: int = Field(
        4 * 1024 * 1024,
        ge=1024,
        description="largest request body (bytes); larger ones get 413 before they are read or parsed",
    )

    # authentication --------------------------------------------------------------------------------------
    api_keys: str = Field(
        "",
        description="bootstrap keys from the environment, 'role:name:key[,role:name:key...]' (the name is "
        "the audit actor, shown as env:<name>); keys made with 'python -m service create-key' live hashed "
        "in the database",
    )
    auth_disabled: bool = Field(False, description="development only: every request acts as admin")
    open_reads: bool = Field(False, description="GET endpoints of families/zones/specs without a key")
    open_health: bool = Field(True, description="/healthz and /readyz without a key")
    open_metrics: bool = Field(True, description="/metrics without a key (Prometheus scrape)")
    auth_cache_ttl_s: float = Field(
        5.0, ge=0, description="how long a key lookup is cached (revocation delay)"
    )

    # policy cache ----------------------------------------------------------------------------------------
    policy_cache_ttl_s: float = Field(
        0.5, ge=0, description="how often a process re-checks a zone's version in the DB (cross-process)"
    )

    # safety layer ----------------------------------------------------------------------------------------
    control_step_s: float = Field(900.0, gt=0, description="nominal control step (15 min)")
    stale_after_s: float = Field(1800.0, gt=0, description="observation older than this -> fallback")
    max_clock_skew_s: float = Field(
        300.0, ge=0, description="observation time further in the future than this -> fallback (stale)"
    )
    staleness_clock: Literal["server", "zone"] = Field(
        "server",
        description="what an observation's age is measured against: 'server' = the server's wall clock; "
        "'zone' = the newest timestamp this process has seen for the zone (simulated or replayed plants "
        "whose clock runs faster than the wall clock; no future-skew check)",
    )
    setpoint_validity_s: float = Field(
        1800.0,
        gt=0,
        description="an action response's setpoints are valid until its timestamp + this (valid_until); a "
        "BMS holds them that long when the service is unreachable, then runs its local fallback law",
    )
    actions_on_invalid: Literal["reject", "fallback"] = Field(
        "reject",
        description="default for a bad observation (missing, non-finite, out of range): 422, or the "
        "fallback controller; a request may override it with on_invalid",
    )
    rate_limit_fraction: float = Field(
        0.25, gt=0, le=1, description="max change of each action per control step, fraction of its range"
    )
    handoff_enter_margin_c: float = Field(
        0.2, ge=0, description="policy -> fallback when the zone is further than this outside its band (C)"
    )
    handoff_enter_margin_rh: float = Field(2.0, ge=0, description="same for the humidity band (%RH)")
    handoff_enter_steps: int = Field(
        2,
        ge=1,
        description="... on this many consecutive control steps (one noisy or lagging reading past the margin "
        "does not hand off; the envelope already pulls the policy back that step) ...",
    )
    handoff_enter_now_margin_c: float = Field(
        0.5, ge=0, description="... or on the first step the zone is further than this outside its band (C)"
    )
    handoff_enter_now_margin_rh: float = Field(5.0, ge=0, description="same for the humidity band (%RH)")
    handoff_return_margin_c: float = Field(
        0.3, ge=0, description="fallback -> policy only after the zone is this far inside its band (C) ..."
    )
    handoff_return_margin_rh: float = Field(1.0, ge=0, description="... and this far inside (%RH) ...")
    handoff_return_steps: int = Field(8, ge=1, description="... for this many consecutive control steps")
    envelope_margin_c: float = Field(
        0.2,
        ge=0,
        description="the policy may not make a move predicted to take the zone closer than this to a band "
        "edge (C); prediction from the measured coil temperature rise (0.1 rides the edge ~0.4 % cheaper in "
        "HVAC energy and let lagged-sensor plants out of band on 2-6 % of the steps)",
    )
    envelope_return_fraction: float = Field(
        1.0,
        ge=0,
        le=1,
        description="when the zone is already past that margin, the policy's move must be predicted to bring "
        "it this fraction of the way back each step (0: only no further; integral action on the excess)",
    )
    distrust_share: float = Field(
        0.25,
        gt=0,
        le=1,
        description="share of the steps the policy served (in the rolling window) after which the zone was "
        "outside its SLA band, above which the policy is distrusted (the fallback's own steps, its recovery "
        "dwell after a hand-off included, are not counted); decided only after DISTRUST_MIN_STEPS",
    )
    distrust_window_s: float = Field(86400.0, gt=0, description="rolling window of the distrust share (s)")
    distrust_min_steps: int | None = Field(
        None,
        ge=1,
        description="steps a zone is served (since its first step, a re-enable, a new spec revision or a "
        "probation's start) before the distrust share is decided; default: the window's steps (a full window)",
    )
    distrust_probation_after_s: float = Field(
        21600.0,
        gt=0,
        description="a distrusted policy is retried on probation this long after it was distrusted (s; the "
        "hand-off still guards it), doubled per failed probation up to DISTRUST_PROBATION_MAX_S",
    )
    distrust_probation_max_s: float = Field(
        604800.0, gt=0, description="the longest wait before a probation (s; 7 days)"
    )
    distrust_probation_min_steps: int = Field(
        8,
        ge=1,
        description="on probation, the share is decided after this many of the policy's steps (a policy that "
        "fails again is distrusted within hours); DISTRUST_MIN_STEPS served steps without that restore trust",
    )
    fallback_gain: float = Field(
        _LAW.gain, ge=0, le=1, description="fallback law: C of supply setpoint per C of zone error per step"
    )
    fallback_damping: float = Field(
        _LAW.damping, ge=0, le=1, description="fallback law: C of supply setpoint per C change of zone error"
    )
    fallback_max_supply_step_c: float = Field(
        _LAW.max_supply_step_c, gt=0, description="fallback law: supply-setpoint rate limit (C per step)"
    )
    fallback_target_offset_c: float = Field(
        _LAW.target_offset_c,
        ge=-0.9,
        le=0.9,
        description="fallback law drives the zone to (setpoint - offset), inside the band (negative: above the "
        "setpoint, cheaper; -0.3 keeps 0.7 C to the warm edge of a +-1 C band)",
    )
    fallback_cooling_fade_start_c: float = Field(
        _LAW.cooling_fade_start_c,
        ge=0,
        description="fallback law: the airflow ramp's extra cooling is compensated in full while the zone is "
        "at most this far above its target, fading out over the next 1 C",
    )
    fallback_airflow_floor: float = Field(
        _LAW.airflow_floor,
        ge=0,
        le=1,
        description="fallback law: the airflow fraction the fan settles at while the supply loop has room "
        "(it rises to the safe side as the supply command nears its cold bound, the coil lags, the zone runs "
        "hot or a load rise is scheduled); the site's tuned PI airflow is a good value",
    )
    fallback_humidity_gain: float = Field(
        _LAW.humidity_gain,
        ge=0,
        le=1,
        description="fallback law: humidity-unit command per %RH of humidity error per step (the integral "
        "action; a full command moves zone 2's RH by ~3 %RH at 22 C, ~18 %RH at 27 C: with a lagged, noisy "
        "sensor 0.03 already swings the RH 7.5 %RH in 2 h)",
    )
    fallback_humidity_damping: float = Field(
        _LAW.humidity_damping,
        ge=0,
        le=1,
        description="fallback law: humidity-unit command per %RH change of humidity error",
    )
    fallback_humidity_target_offset_rh: float = Field(
        _LAW.humidity_target_offset_rh,
        ge=0,
        description="fallback law drives the zone's RH to (setpoint - offset)",
    )

    # telemetry -------------------------------------------------------------------------------------------
    telemetry_auto_regenerate: bool = Field(True, description="sustained mu change -> new policy")
    mu_change_threshold: float = Field(3.0, gt=0, description="server units")
    mu_change_z: float = Field(
        3.0, ge=0, description="a change must also exceed this many standard errors of the estimate"
    )
    mu_sustain_minutes: float = Field(30.0, ge=0, description="of sample time the change must persist")
    mu_min_dwell_minutes: float = Field(
        360.0, ge=0, description="sample time between two telemetry regenerations (at most 4 a day)"
    )
    mu_sustain_arrival_minutes: float | None = Field(
        None,
        ge=0,
        description="and of arrival time (wall clock; the zone's newest sample time with "
        "staleness_clock=zone), so one post spanning the window cannot regenerate at once; "
        "default: mu_sustain_minutes",
    )
    mu_window_minutes: float = Field(
        1440.0, gt=0, description="longest sliding window (sample time) of the design-load estimator"
    )
    telemetry_bucket_s: float = Field(300.0, gt=0, description="aggregation bucket of stored telemetry")
    crac_specific_fan_heat: float = Field(
        SPECIFIC_FAN_HEAT,
        ge=0,
        le=3.0,
        description="kW of CRAC fan heat per kg/s of design airflow at full speed, in the online heat balance "
        "where the samples carry no crac_fan_power reading: design fan kW / design airflow kg/s of the site's "
        "cooling units",
    )
    crac_specific_fan_heat_spread: float = Field(
        SPECIFIC_FAN_HEAT_SPREAD,
        ge=0,
        le=3.0,
        description="its one-sigma uncertainty, carried into the airflow estimate's error (smaller where the "
        "units' fan data are known)",
    )

    # step records ----------------------------------------------------------------------------------------
    step_flush_interval_s: float = Field(0.2, gt=0, description="step-record batch interval (s)")
    step_queue_max: int = Field(
        100_000,
        ge=1,
        description="buffered step records (kept and retried through a database outage) before new ones "
        "are dropped",
    )

    # process ---------------------------------------------------------------------------------------------
    gc_freeze: bool = Field(
        True,
        description="after start-up, collect once and freeze the start-up heap out of the garbage "
        "collector's later scans (service.interpreter)",
    )
    gc_young_threshold: int = Field(
        50_000,
        ge=100,
        le=10_000_000,
        description="allocations between two young-generation collections (CPython's default: 700); a "
        "batch's objects then die young instead of filling the old generations",
    )
    switch_interval_s: float = Field(
        0.005,
        gt=0,
        le=0.1,
        description="the interpreter's GIL switch interval (CPython's default): how long a thread back from "
        "the database waits for a running batch at most; 0.001 shortens spec posts' tail under saturating "
        "single actions (p99 ~100 against ~190 ms) and costs ~37 % of the batch rate",
    )

    # metrics ---------------------------------------------------------------------------------------------
    max_zone_labels: int = Field(200, ge=1, description="per-zone metric series; further zones -> '_other'")
    zone_stale_after_s: float = Field(
        1800.0,
        gt=0,
        description="a zone whose last control step reached the service longer ago than this (server wall "
        "clock) is stale: its zone view's SLA state reads 'stale', dcopilot_zone_sla_ok reads 0 and the "
        "shipped alert DCoPilotZoneSilent fires (default: two missed 15-min steps, when the BMS has also "
        "stopped holding the last setpoints, DCOPILOT_SETPOINT_VALIDITY_S)",
    )

    @field_validator("api_keys")
    @classmethod
    def _check_keys(cls, v: str) -> str:
        names = set()
        for i, item in enumerate(filter(None, (p.strip() for p in v.split(",")))):
            parts = item.split(":", 2)
            if len(parts) != 3:
                raise ValueError(
                    f"DCOPILOT_API_KEYS entry {i + 1} has no name: entries are 'role:name:key' (the name is "
                    "shown as the audit actor; the key is never shown)"
                )
            role, name, key = parts
            if role not in ROLES or not _KEY_NAME.fullmatch(name) or len(key) < 16:
                raise ValueError(
                    f"DCOPILOT_API_KEYS entry {i + 1} ({role}:{name}:...): entries are 'role:name:key' with "
                    f"role in {ROLES}, a name of 1-32 letters, digits, '.', '_' or '-', and a key of at "
                    "least 16 characters"
                )
            if name in names:
                raise ValueError(f"DCOPILOT_API_KEYS: the name {name!r} is used twice")
            names.add(name)
        return v

    @model_validator(mode="after")
    def _check_handoff_margins(self) -> Settings:
        for unit in ("c", "rh"):
            enter = getattr(self, f"handoff_enter_margin_{unit}")
            now = getattr(self, f"handoff_enter_now_margin_{unit}")
            if now < enter:
                raise ValueError(
                    f"DCOPILOT_HANDOFF_ENTER_NOW_MARGIN_{unit.upper()} ({now:g}) must be at least "
                    f"DCOPILOT_HANDOFF_ENTER_MARGIN_{unit.upper()} ({enter:g}): past it one step hands off"
                )
        return self

    @cached_property
    def fallback_tuning(self) -> FallbackTuning:
        """The fallback law's constants: :data:`FALLBACK_TUNABLE` from the ``fallback_*`` settings, the
        rest the law's own defaults (one :class:`FallbackTuning` for the service and the emulator)."""
        return replace(_LAW, **{name: getattr(self, f"fallback_{name}") for name in FALLBACK_TUNABLE})

    @cached_property
    def env_keys(self) -> list[tuple[str, str, str]]:
        """``[(role, name, key)]`` from :attr:`api_keys`."""
        out = []
        for item in filter(None, (p.strip() for p in self.api_keys.split(","))):
            role, name, key = item.split(":", 2)
            out.append((role, name, key))
        return out


def settings_error_line(exc: Exception) -> str:
    """One line naming each bad setting (``DCOPILOT_<NAME>``) and what is wrong, for a start-up refusal."""
    errors = getattr(exc, "errors", None)
    if not callable(errors):
        return f"invalid configuration: {exc}"
    parts = []
    for e in errors():
        loc = ".".join(str(p) for p in e.get("loc", ()))
        name = f"DCOPILOT_{loc.upper()}" if loc else "configuration"
        msg = str(e.get("msg", "invalid")).removeprefix("Value error, ")
        parts.append(msg if msg.startswith((name, "DCOPILOT_")) else f"{name}: {msg}")
    return "invalid setting: " + "; ".join(" ".join(p.split()) for p in parts)
