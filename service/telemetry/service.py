"""Telemetry ingestion: aggregate samples per bucket, update the mu estimate, and on a sustained change
generate and activate a new policy (a ``source=telemetry`` revision)."""

from __future__ import annotations

import bisect
import math
import time
from collections.abc import Callable

from sqlalchemy.orm import Session

from policy_artefact import Artefact
from policy_artefact.previous_action import previous_name
from service.actions import repository as actions_repo
from service.db.models import SpecRevision, TelemetryAggregate, Zone
from service.db.unit_of_work import after_commit
from service.errors import InvalidInputError
from service.metrics import ServiceMetrics
from service.policies.cache import PolicyCache
from service.settings import Settings
from service.specs import repository as specs_repo
from service.specs import service as specs
from service.telemetry import repository as repo
from service.telemetry.plant_context_estimate import CoilBucket, estimate_plant_context
from service.telemetry.power_line import Bucket
from service.telemetry.schemas import MuVectorOut, Sample, TelemetryOut, TelemetryPost
from service.telemetry.server_units import PowerModel, decide, estimate
from service.telemetry.server_units import RegenerationPolicy as ChangePolicy
from service.timestamps import valid_time
from service.units import convert, unit_hint
from service.zones import repository as zones_repo
from service.zones.missing import not_found

MU = specs.ESTIMATED_MU
AIRFLOW = "airflow_fraction"  # the served action the heat balance pairs with each sample
READBACK = previous_name(AIRFLOW)  # a sample's measured airflow over its interval, when the BMS sends it
COIL_READINGS = ("zone_air_temperature", "supply_air_temperature", "outdoor_dry_bulb")
# telemetry points beyond the artefact's observations: name -> (unit, low, high)
FAN_POWER = "crac_fan_power"  # the cooling unit's fan power (its heat enters the room), metered at its drive
# plant points a sample may carry beyond the artefact's observations: the metered fan, the fan's airflow
PLANT_POINTS = {FAN_POWER: ("kW", 0.0, 2000.0), READBACK: ("1", 0.0, 1.0)}
RecentSteps = Callable[[str], list[tuple[float, dict[str, float]]]]


def _points(art: Artefact) -> dict[str, tuple[str, float, float]]:
    """name -> (unit, low, high) of every reading a sample may carry: the artefact's observations, then the
    plant points beyond them (`PLANT_POINTS`; an observation of the same name wins)."""
    points = {v.name: (v.unit, v.low, v.high) for v in art.manifest.observations}
    return {**PLANT_POINTS, **points}


def _in_family_units(art: Artefact, units: dict[str, str] | None, samples: list[Sample]) -> list[Sample]:
    """The samples with `it_power` and `extra` readings converted where `units` declares another unit."""
    if not units:
        return samples
    family_units = {k: unit for k, (unit, _, _) in _points(art).items()}
    out = []
    for s in samples:
        values = convert({"it_power": s.it_power, **(s.extra or {})}, units, family_units, "samples")
        extra = {k: values[k] for k in s.extra} if s.extra else s.extra
        out.append(s.model_copy(update={"it_power": values["it_power"], "extra": extra}))
    return out


def _check_samples(art: Artefact, samples: list[Sample]) -> None:
    points = _points(art)
    bounds = {k: (lo, hi) for k, (_, lo, hi) in points.items()}
    units = {k: unit for k, (unit, _, _) in points.items()}
    for i, s in enumerate(samples):
        lo, hi = bounds.get("it_power", (0.0, math.inf))
        if not lo <= s.it_power <= hi:
            hint = unit_hint("it_power", s.it_power, "kW", lo, hi)
            raise InvalidInputError(
                f"samples.{i}.it_power={s.it_power:g} kW is outside the plausible range [{lo:g}, {hi:g}]{hint}",
                f"samples.{i}.it_power",
            )
        for name, x in (s.extra or {}).items():
            if name not in bounds:
                raise InvalidInputError(
                    f"samples.{i}.extra: unknown name {name!r}; known names {sorted(bounds)}",
                    f"samples.{i}.extra.{name}",
                )
            lo, hi = bounds[name]
            if not lo <= x <= hi:
                hint = unit_hint(name, x, units[name], lo, hi)
                raise InvalidInputError(
                    f"samples.{i}.extra.{name}={x:g} is outside the plausible range [{lo:g}, {hi:g}]{hint}",
                    f"samples.{i}.extra.{name}",
                )


def _aggregate(
    session: Session,
    zone_id: str,
    samples: list[Sample],
    model: PowerModel | None,
    settings: Settings,
    flows: list[float | None],
) -> dict[float, TelemetryAggregate]:
    """Add the samples to their buckets; `flows[i]` is the airflow fraction served before sample i."""
    width = settings.telemetry_bucket_s
    window = settings.mu_window_minutes * 60.0
    t_min = min(s.timestamp for s in samples)
    t_max = max(s.timestamp for s in samples)
    rows = repo.buckets_between(session, zone_id, math.floor((t_min - window) / width) * width - width, t_max)
    now = time.time()
    for s, flow in sorted(zip(samples, flows, strict=True), key=lambda x: x[0].timestamp):
        start = math.floor(s.timestamp / width) * width
        row = rows.get(start)
        if row is None:
            row = TelemetryAggregate(
                zone_id=zone_id,
                bucket_start=start,
                n=0,
                it_power_sum=0.0,
                it_power_min=s.it_power,
                it_power_max=s.it_power,
                utilisation_sum=0.0,
                per_unit_power_sum=0.0,
                extra_sums={},
                updated_at=now,
            )
            repo.add(session, row)
            rows[start] = row
        row.n += 1
        row.it_power_sum += s.it_power
        row.it_power_min = min(row.it_power_min, s.it_power)
        row.it_power_max = max(row.it_power_max, s.it_power)
        row.utilisation_sum += s.workload_utilisation
        if model is not None:
            row.per_unit_power_sum += model.per_unit_kw(s.workload_utilisation)
        if s.extra:
            sums = dict(row.extra_sums or {})
            for k, v in s.extra.items():
                sums[k] = sums.get(k, 0.0) + v
            row.extra_sums = sums
        ex = s.extra or {}
        if flow is not None and all(k in ex for k in COIL_READINGS):
            tz, ts, t_out = (ex[k] for k in COIL_READINGS)
            row.coil_n = (row.coil_n or 0) + 1
            row.coil_time_offset_sum = (row.coil_time_offset_sum or 0.0) + (s.timestamp - start)
            row.coil_it_power_sum = (row.coil_it_power_sum or 0.0) + s.it_power
            row.coil_heat_sum = (row.coil_heat_sum or 0.0) + flow * (tz - ts)
            row.coil_fan_sum = (row.coil_fan_sum or 0.0) + flow**3
            row.coil_envelope_sum = (row.coil_envelope_sum or 0.0) + (t_out - tz)
            row.coil_zone_temperature_sum = (row.coil_zone_temperature_sum or 0.0) + tz
            if FAN_POWER in ex:
                row.coil_fan_power_n = (row.coil_fan_power_n or 0) + 1
                row.coil_fan_power_sum = (row.coil_fan_power_sum or 0.0) + ex[FAN_POWER]
        row.updated_at = now
    return rows


def _coil_buckets(rows: dict[float, TelemetryAggregate]) -> list[CoilBucket]:
    out = []
    for r in rows.values():
        if r.coil_n:
            sums = (r.coil_it_power_sum, r.coil_heat_sum, r.coil_fan_sum, r.coil_envelope_sum)
            out.append(
                CoilBucket(
                    r.bucket_start, r.coil_n, r.coil_time_offset_sum, *sums, r.coil_zone_temperature_sum,
                    r.coil_fan_power_sum or 0.0, r.coil_fan_power_n or 0,
                )
            )  # fmt: skip
    return out


def _buckets(rows: dict[float, TelemetryAggregate]) -> list[Bucket]:
    out = []
    for r in rows.values():
        tz = (r.extra_sums or {}).get("zone_air_temperature")
        out.append(Bucket(r.bucket_start, r.n, r.it_power_sum, r.utilisation_sum, r.per_unit_power_sum, tz))
    return out


class TelemetryService:
    """Telemetry posts: aggregate, re-estimate mu, and regenerate the policy on a sustained change."""

    def __init__(
        self,
        spec_service: specs.SpecService,
        metrics: ServiceMetrics,
        settings: Settings,
        recent_steps: RecentSteps | None = None,
        cache: PolicyCache | None = None,
    ) -> None:
        self._specs, self._metrics, self._settings = spec_service, metrics, settings
        self._recent_steps = recent_steps
        self._cache = cache  # refreshed with a zone's new plant-context inputs after each commit

    def _served_airflow(
        self, session: Session, zone_id: str, art: Artefact, samples: list[Sample]
    ) -> list[float | None]:
        """For each sample, the airflow fraction that ran while its IT power was averaged: the sample's own
        read-back (``extra.previous_airflow_fraction``: what the fan ran, measured by the BMS; the only source
        for a supervisory zone, whose site loop sets the fan), else the setpoint the service served for the
        step before it (the latest step record strictly before the sample, at most two control steps old).
        None where there is neither (a BMS on its local fallback, an outage)."""
        if AIRFLOW not in art.action_names:
            return [None] * len(samples)
        read = [(s.extra or {}).get(READBACK) for s in samples]
        if all(x is not None for x in read):
            return read
        max_age = 2.0 * self._settings.control_step_s
        t0 = min(s.timestamp for s in samples) - max_age
        t1 = max(s.timestamp for s in samples)
        served = dict(actions_repo.served_between(session, zone_id, t0, t1))
        if self._recent_steps is not None:
            served.update((t, a) for t, a in self._recent_steps(zone_id) if t0 <= t <= t1)
        times = sorted(t for t, a in served.items() if AIRFLOW in a)
        out: list[float | None] = []
        for s in samples:
            i = bisect.bisect_left(times, s.timestamp) - 1
            ok = i >= 0 and s.timestamp - times[i] <= max_age
            out.append(float(served[times[i]][AIRFLOW]) if ok else None)
        return [r if r is not None else o for r, o in zip(read, out, strict=True)]

    def ingest(self, session: Session, zone_id: str, body: TelemetryPost, actor: str) -> TelemetryOut:
        metrics, settings = self._metrics, self._settings
        zone = zones_repo.lock(session, zone_id)
        if zone is None:
            raise not_found(session, zone_id)  # never existed, or archived: when and by whom
        art = self._specs.registry.for_zone(zone.family)
        samples = _in_family_units(art, body.units, body.samples)
        _check_samples(art, samples)
        model = PowerModel.from_manifest(art.manifest.mu_estimator)
        flows = self._served_airflow(session, zone_id, art, samples)
        rows = _aggregate(session, zone_id, samples, model, settings, flows)
        session.flush()
        vector = self._mu_vector(session, zone, art, rows, samples, model)
        metrics.telemetry_samples.labels(art.family).inc(len(samples))
        if model is None or MU not in art.mu_names:
            return TelemetryOut(
                zone_id=zone_id,
                accepted=len(body.samples),
                regenerated=False,
                mu_estimate=None,
                mu_active=None,
                pending_since=None,
                mu_vector=vector,
                note=f"family {art.family!r} has no server-unit estimator; samples stored, mu vector reported",
            )
        revs = self._track(session, zone, art, rows, samples, actor, model)
        active = specs_repo.by_id(session, zone.active_spec_id)
        if zone.mu_estimate is not None:
            gauge, value = metrics.zone_mu_estimate.labels(metrics.zone(zone_id)), zone.mu_estimate
            after_commit(session, lambda: gauge.set(value))
        return TelemetryOut(
            zone_id=zone_id,
            accepted=len(body.samples),
            regenerated=bool(revs),
            spec=specs.revision_view(revs[-1], zone.active_spec_id) if revs else None,
            mu_estimate=zone.mu_estimate,
            mu_estimate_stderr=zone.mu_estimate_stderr,
            mu_estimate_status=zone.mu_estimate_status,
            mu_active=float(active.mu[MU]) if active is not None else None,
            pending_since=valid_time(zone.mu_pending_since),
            mu_vector=vector,
        )

    def _mu_vector(
        self,
        session: Session,
        zone: Zone,
        art: Artefact,
        rows: dict[float, TelemetryAggregate],
        samples: list[Sample],
        model: PowerModel | None,
    ) -> MuVectorOut | None:
        """The whole mu (plant_context_estimate) at the newest sample's bucket end, stored on the zone.
        Regeneration follows the server-unit estimate; an artefact with plant-context inputs reads the ``ok``
        estimates of those (service.policies.plant_context)."""
        width, window = self._settings.telemetry_bucket_s, self._settings.mu_window_minutes * 60.0
        t_last = max(s.timestamp for s in samples)
        if zone.mu_vector and float(zone.mu_vector.get("t", -math.inf)) > t_last:
            return MuVectorOut.of(zone.mu_vector)  # late samples do not roll the estimate back
        envelope = None
        if model is not None and MU in art.mu_names:
            i = art.mu_names.index(MU)
            envelope = (float(art.mu_low[i]) * model.peak, float(art.mu_high[i]) * model.peak)
        end = math.floor(t_last / width) * width + width
        fan = (self._settings.crac_specific_fan_heat, self._settings.crac_specific_fan_heat_spread)
        vec = estimate_plant_context(
            _buckets(rows), _coil_buckets(rows), end, window, envelope, art.context_bounds, fan
        )
        stored = zone.mu_vector = {**vec.as_dict(), "t": min(end, t_last)}
        if art.plant_context and self._cache is not None:
            cache, zone_id = self._cache, zone.id
            after_commit(session, lambda: cache.update_plant_context(zone_id, stored))
        return MuVectorOut.of(stored)

    def _track(
        self,
        session: Session,
        zone: Zone,
        art: Artefact,
        rows: dict[float, TelemetryAggregate],
        samples: list[Sample],
        actor: str,
        model: PowerModel,
    ) -> list[SpecRevision]:
        """Walk the bucket ends this post touched in time order; update the estimate (service.telemetry.
        estimator) and the pending change; activate a telemetry revision when `decide` says so."""
        settings = self._settings
        width, window = settings.telemetry_bucket_s, settings.mu_window_minutes * 60.0
        buckets = _buckets(rows)
        t_last = max(s.timestamp for s in samples)
        ends = sorted({math.floor(s.timestamp / width) * width + width for s in samples})
        lo, hi = float(art.mu_low[0]), float(art.mu_high[0])
        policy = ChangePolicy(settings.mu_change_threshold, settings.mu_change_z, settings.mu_sustain_minutes * 60.0,
                              settings.mu_min_dwell_minutes * 60.0)  # fmt: skip
        # what an older version may have stored (e.g. a millisecond time) must not make every sample "late"
        zone.mu_estimate_time = valid_time(zone.mu_estimate_time)
        zone.mu_pending_since = valid_time(zone.mu_pending_since)
        zone.mu_regenerated_at = valid_time(zone.mu_regenerated_at)
        if zone.mu_pending_since is None:
            zone.mu_pending_arrival = None
        # the arrival clock: this post's wall time, or with a simulated plant's clock its newest sample
        arrival = t_last if settings.staleness_clock == "zone" else time.time()
        arrival_s = 60.0 * (
            settings.mu_sustain_minutes
            if settings.mu_sustain_arrival_minutes is None
            else settings.mu_sustain_arrival_minutes
        )
        results = []
        for end in ends:
            est, t = estimate(buckets, end, window, model), min(end, t_last)
            if est is None:
                continue
            if zone.mu_estimate_time is not None and t < zone.mu_estimate_time:
                continue  # late samples do not roll the estimate back in time
            zone.mu_estimate, zone.mu_estimate_time = est.server_units, t
            zone.mu_estimate_stderr = est.stderr
            active = specs_repo.by_id(session, zone.active_spec_id)
            if active is None:
                zone.mu_estimate_status, zone.mu_pending_since, zone.mu_pending_arrival = None, None, None
                continue
            d = decide(
                est, float(active.mu[MU]), lo, hi, t, zone.mu_pending_since, zone.mu_regenerated_at, policy
            )
            zone.mu_estimate_status = d.status
            if not (zone.auto_mu and settings.telemetry_auto_regenerate):
                zone.mu_pending_since = zone.mu_pending_arrival = None
                continue
            seen_since, seen_arrival = zone.mu_pending_since, zone.mu_pending_arrival
            zone.mu_pending_since = d.pending_since
            if d.regenerate_to is None:
                if d.pending_since is None:
                    zone.mu_pending_arrival = None
                elif seen_arrival is None:
                    zone.mu_pending_arrival = arrival
                continue
            started = seen_arrival if seen_arrival is not None else arrival
            if (
                arrival - started < arrival_s
            ):  # sustained in sample time, not yet in arrival time (a backfill)
                zone.mu_pending_since = seen_since if seen_since is not None else t
                zone.mu_pending_arrival = started
                continue
            zone.mu_pending_arrival = None
            clipped = (
                ""
                if d.status != "outside_envelope"
                else f" (outside the trained envelope [{lo:g}, {hi:g}]: its edge is used)"
            )
            reason = (
                f"telemetry: {MU} estimate {est.server_units:.1f} +- {est.stderr:.1f}{clipped} differs from the "
                f"active {float(active.mu[MU]):g} by more than max({settings.mu_change_threshold:g}, "
                f"{settings.mu_change_z:g} standard errors), sustained"
            )
            zone.mu_regenerated_at = t
            change = specs.Activation(
                {**active.mu, MU: round(d.regenerate_to, 2)}, dict(active.psi), "telemetry", actor, reason
            )
            results.append(self._specs.activate(session, zone, art, change))
        return results
