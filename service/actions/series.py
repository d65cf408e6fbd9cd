"""The metric series one zone's control steps write, resolved once per zone instead of per step.

A control step writes a dozen series (latency, mode counter, the zone's fallback, share, trust, SLA,
violation, band and reading gauges). Looking each child up by its labels every step cost about a tenth of
the step; :class:`ZoneSeries` holds them. A gauge is written only when its value changes, where the zone
has its own label (its steps are the series' only writer); zones past ``DCOPILOT_MAX_ZONE_LABELS`` share
the ``_other`` label, and their gauges are written every step as before.
"""

from __future__ import annotations

from typing import Any

from service.metrics import OTHER_ZONE, ServiceMetrics

KINDS = ("temperature", "humidity")


class ZoneSeries:
    __slots__ = (
        "_last",
        "_m",
        "_shared",
        "actions",
        "band",
        "distrusted",
        "fallback",
        "fallback_share",
        "fallback_steps",
        "family",
        "latency",
        "pue",
        "reading",
        "violation",
        "violation_total",
        "wue",
        "zone",
    )  # fmt: skip

    def __init__(self, m: ServiceMetrics, zone_id: str, family: str) -> None:
        self._m, self.family = m, family
        self.zone = zone = m.zone(zone_id)
        self._shared = zone == OTHER_ZONE
        self._last: dict[int, float] = {}
        self.latency = m.child(m.action_latency, family)
        self.actions: dict[str, Any] = {}
        self.fallback_steps = m.child(m.fallback_steps, family)
        self.fallback = m.child(m.zone_fallback, zone)
        self.fallback_share = m.child(m.zone_fallback_share, zone)
        self.distrusted = m.child(m.zone_policy_distrusted, zone)
        self.violation = {k: m.child(m.zone_violation, zone, k) for k in KINDS}
        self.violation_total = {k: m.child(m.zone_violation_total, zone, k) for k in KINDS}
        self.pue = m.child(m.zone_pue, zone)
        self.wue = m.child(m.zone_wue, zone)
        self.reading = {k: m.child(m.zone_reading, zone, k) for k in KINDS}
        self.band = {(k, e): m.child(m.zone_band, zone, k, e) for k in KINDS for e in ("low", "high")}

    def set(self, gauge: Any, value: float) -> None:
        """``gauge.set(value)``, skipped when this zone set the same value last (own label only)."""
        key = id(gauge)
        if self._shared or self._last.get(key) != value:
            gauge.set(value)
            self._last[key] = value

    def count(self, controller: str) -> None:
        """One more action served by ``controller`` (policy | fallback)."""
        child = self.actions.get(controller)
        if child is None:
            child = self.actions[controller] = self._m.child(self._m.actions, self.family, controller)
        child.inc()
