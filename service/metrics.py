"""Every Prometheus metric of the service, on the service's own CollectorRegistry.

Labels are bounded: family (artefact folders), source/mode/kind (fixed vocabularies), route (route
templates) and zone (capped at ``max_zone_labels``; later zones share the label ``_other``).

A zone's last-step age and SLA state are computed at scrape time (:class:`ZoneLastSteps`): a zone whose
BMS went silent shows a growing age and an SLA state of 0, never a frozen "in band".
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

from prometheus_client import (
    GC_COLLECTOR,
    PLATFORM_COLLECTOR,
    PROCESS_COLLECTOR,
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    disable_created_metrics,
)
from prometheus_client.core import GaugeMetricFamily
from prometheus_client.registry import Collector

from service.actions.safety.vocabulary import Controller, FallbackReason, OverrideKind

disable_created_metrics()  # no *_created series: they double the scrape for no dashboard value

GENERATION_BUCKETS = (2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 5e-2, 0.1, 1.0)
ACTION_BUCKETS = (5e-6, 1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 5e-3, 1e-2, 0.1)
HTTP_BUCKETS = (1e-4, 2.5e-4, 5e-4, 1e-3, 2.5e-3, 5e-3, 1e-2, 2.5e-2, 5e-2, 0.1, 0.25, 1.0, 5.0)

# the vocabularies of the bounded labels
# the safety counter's kind label: an override kind (per changed action) or the fallback (per reason)
OVERRIDE_KINDS = (*OverrideKind, Controller.FALLBACK)
FALLBACK_REASONS = tuple(FallbackReason)
CONTROLLERS = tuple(Controller)
VIOLATION_KINDS = ("temperature", "humidity")
OTHER_ZONE = "_other"


class ZoneLastSteps(Collector):
    """Per zone label: the wall-clock time this process received the zone's last control step and whether
    that step was inside every SLA band. Exported at scrape time as

    - ``dcopilot_zone_last_step_age_seconds{zone}``: scrape time minus that time (grows while the zone is
      silent; measured on the server's clock whatever DCOPILOT_STALENESS_CLOCK says);
    - ``dcopilot_zone_sla_ok{zone}``: 1 when the last step was in band, 0 when it was not **or when it is
      older than ``stale_after_s``** (a silent zone is not known to be in band);
    - ``dcopilot_stale_after_seconds``: that threshold (DCOPILOT_ZONE_STALE_AFTER_S), so alert rules
      compare against the service's own setting.

    Only zones ``live(label)`` accepts are exported (the app passes the policy cache: an archived zone's
    series disappear); ``_other`` holds the newest step of the zones past the label cap.
    """

    def __init__(self, stale_after_s: float, clock: Callable[[], float] = time.time) -> None:
        self.stale_after_s, self._clock = stale_after_s, clock
        self._last: dict[str, tuple[float, bool | None]] = {}
        self.live: Callable[[str], bool] = lambda _zone: True

    def seen(self, zone: str, at: float, sla_ok: bool | None) -> None:
        """A step of zone label `zone` received at `at` (epoch s); `sla_ok` None (no band judged) keeps the
        previous state."""
        old = self._last.get(zone)
        if old is not None and old[0] > at:
            return  # a seeded (restart) or out-of-order time never moves the last step back
        self._last[zone] = (at, old[1] if sla_ok is None and old is not None else sla_ok)

    def describe(self) -> Iterator[GaugeMetricFamily]:
        return iter(self._families())

    def collect(self) -> Iterator[GaugeMetricFamily]:
        age, ok, threshold = self._families()
        now = self._clock()
        for zone, (at, in_band) in list(self._last.items()):
            if zone != OTHER_ZONE and not self.live(zone):
                continue
            seconds = max(0.0, now - at)
            age.add_metric([zone], seconds)
            if in_band is not None:
                ok.add_metric([zone], 1.0 if in_band and seconds <= self.stale_after_s else 0.0)
        threshold.add_metric([], self.stale_after_s)
        return iter((age, ok, threshold))

    @staticmethod
    def _families() -> tuple[GaugeMetricFamily, GaugeMetricFamily, GaugeMetricFamily]:
        return (
            GaugeMetricFamily(
                "dcopilot_zone_last_step_age_seconds",
                "seconds since this process received the zone's last control step (server clock)",
                labels=["zone"],
            ),
            GaugeMetricFamily(
                "dcopilot_zone_sla_ok",
                "1 when the last step was inside every SLA band and is at most "
                "dcopilot_stale_after_seconds old, else 0",
                labels=["zone"],
            ),
            GaugeMetricFamily(
                "dcopilot_stale_after_seconds",
                "a zone whose last step is older than this is stale (DCOPILOT_ZONE_STALE_AFTER_S)",
            ),
        )


class ServiceMetrics:
    def __init__(self, max_zone_labels: int = 200, zone_stale_after_s: float = 1800.0) -> None:
        self.registry = r = CollectorRegistry(auto_describe=True)
        self._max_zones = max_zone_labels
        self._zones: set[str] = set()
        self._lock = threading.Lock()
        self._children: dict[tuple[int, tuple[str, ...]], Any] = {}
        # process_* (CPU, memory, open fds, start time) and python_* (version, GC) of this process
        for collector in (PROCESS_COLLECTOR, PLATFORM_COLLECTOR, GC_COLLECTOR):
            r.register(collector)

        self.http_requests = Counter(
            "dcopilot_http_requests", "HTTP requests", ["route", "method", "status"], registry=r
        )
        self.http_latency = Histogram(
            "dcopilot_http_request_duration_seconds",
            "HTTP request handling time in the service",
            ["route"],
            buckets=HTTP_BUCKETS,
            registry=r,
        )
        self.generation_latency = Histogram(
            "dcopilot_policy_generation_seconds",
            "hypernetwork forward: spec -> main-policy weights",
            ["family"],
            buckets=GENERATION_BUCKETS,
            registry=r,
        )
        self.action_latency = Histogram(
            "dcopilot_action_compute_seconds",
            "observation -> setpoints inside the service (policy forward + safety layer)",
            ["family"],
            buckets=ACTION_BUCKETS,
            registry=r,
        )
        self.actions = Counter("dcopilot_actions", "actions served", ["family", "mode"], registry=r)
        self.spec_revisions = Counter(
            "dcopilot_spec_revisions", "spec revisions activated", ["family", "source"], registry=r
        )
        self.extrapolations = Counter(
            "dcopilot_extrapolations", "spec revisions outside the trained envelope", ["family"], registry=r
        )
        self.safety_overrides = Counter(
            "dcopilot_safety_overrides",
            "safety-layer overrides: kind clamp|rate_limit|envelope (per action changed) or fallback (per "
            "step), "
            "reason the fallback reason or the action name",
            ["family", "kind", "reason"],
            registry=r,
        )
        self.fallback_steps = Counter(
            "dcopilot_fallback_steps",
            "control steps served by the fallback controller",
            ["family"],
            registry=r,
        )
        self.telemetry_samples = Counter(
            "dcopilot_telemetry_samples", "telemetry samples accepted", ["family"], registry=r
        )
        self.step_repeats = Counter(
            "dcopilot_step_repeats",
            "control steps whose (zone, timestamp) was already served: answered again from memory "
            "(replayed, a gateway's retry) or refused as a different request for the same step (conflict)",
            ["outcome"],
            registry=r,
        )
        self.step_replayed = self.step_repeats.labels("replayed")  # children made once: the hot path
        self.step_conflicts = self.step_repeats.labels("conflict")
        self.step_records_dropped = Counter(
            "dcopilot_step_records_dropped", "action step records that could not be stored", registry=r
        )
        self.step_queue = Gauge(
            "dcopilot_step_record_queue", "step records waiting to be written", registry=r
        )
        self.step_write_failures = Counter(
            "dcopilot_step_record_write_failures",
            "failed batch writes of step records (the batch stays buffered and is retried)",
            registry=r,
        )
        self.db_up = Gauge(
            "dcopilot_database_up", "1 when the last database probe answered in time, else 0", registry=r
        )
        self.version_checks = Counter(
            "dcopilot_policy_version_checks",
            "cross-process zone version checks: done, or skipped while the database is unreachable",
            ["result"],
            registry=r,
        )
        self.policy_reloads = Counter(
            "dcopilot_policy_cache_reloads",
            "zone policies (re)loaded into this process",
            ["reason"],
            registry=r,
        )
        self.artefacts = Gauge(
            "dcopilot_artefact_info", "loaded artefacts (value 1)", ["family", "version", "hash"], registry=r
        )
        self.artefact_errors = Gauge(
            "dcopilot_artefact_load_errors", "artefact folders that failed to load", registry=r
        )
        self.artefact_refused = Gauge(
            "dcopilot_artefact_refused",
            "1 per refused artefact folder, by reason (malformed | unsigned | tampered | misnamed | duplicate)",
            ["folder", "reason"],
            registry=r,
        )
        # per zone
        self.zone_violation = Gauge(
            "dcopilot_zone_violation",
            "SLA violation of the last step, max(0, |x - setpoint| - band): C (temperature), %RH (humidity)",
            ["zone", "kind"],
            registry=r,
        )
        self.zone_violation_total = Counter(  # was dcopilot_zone_violation_hours_total (C·h): x 3600
            "dcopilot_zone_violation_seconds",
            "accumulated SLA violation x step length in seconds: C·s (temperature), %RH·s (humidity)",
            ["zone", "kind"],
            registry=r,
        )
        self.zone_last_steps = ZoneLastSteps(zone_stale_after_s)  # age and sla_ok, at scrape time
        r.register(self.zone_last_steps)
        self.zone_fallback = Gauge(
            "dcopilot_zone_fallback_active",
            "1 when the last action came from the fallback",
            ["zone"],
            registry=r,
        )
        self.zone_fallback_share = Gauge(
            "dcopilot_zone_fallback_share",
            "share of the steps the policy served in the rolling day after which the zone was out of band "
            "(distrust above DCOPILOT_DISTRUST_SHARE, once DCOPILOT_DISTRUST_MIN_STEPS were served)",
            ["zone"],
            registry=r,
        )
        self.zone_policy_distrusted = Gauge(
            "dcopilot_zone_policy_distrusted",
            "1 while the zone's policy is distrusted (the fallback serves until its probation, a re-enable or "
            "a new spec revision)",
            ["zone"],
            registry=r,
        )
        self.zone_pue = Gauge(
            "dcopilot_zone_pue", "PUE of the last step, (IT + HVAC power) / IT power", ["zone"], registry=r
        )
        self.zone_wue = Gauge(
            "dcopilot_zone_wue", "WUE of the last step, water / IT energy (L/kWh)", ["zone"], registry=r
        )
        self.zone_reading = Gauge(
            "dcopilot_zone_reading",
            "last zone reading used by the action path: temperature (C), humidity (%RH)",
            ["zone", "kind"],
            registry=r,
        )
        self.zone_band = Gauge(
            "dcopilot_zone_sla_band",
            "edges of the active SLA band: temperature (C), humidity (%RH); edge low|high",
            ["zone", "kind", "edge"],
            registry=r,
        )
        self.zone_mu_estimate = Gauge(
            "dcopilot_zone_mu_estimate", "telemetry estimate of server_units", ["zone"], registry=r
        )

    def child(self, metric: Any, *labels: str) -> Any:
        """``metric.labels(*labels)``, cached: the control path sets a dozen series per step, and the
        labels are bounded, so the cache is too."""
        key = (id(metric), labels)
        found = self._children.get(key)
        if found is None:
            found = self._children[key] = metric.labels(*labels)
        return found

    def zone(self, zone_id: str) -> str:
        """The metric label for a zone (bounded cardinality)."""
        if zone_id in self._zones:
            return zone_id
        with self._lock:
            if len(self._zones) < self._max_zones:
                self._zones.add(zone_id)
                return zone_id
        return OTHER_ZONE
