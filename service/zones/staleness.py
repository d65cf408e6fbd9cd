"""A silent BMS is noticed: the last-step age metric starts from the stored steps at start-up and only
follows zones this process holds (see :class:`service.metrics.ZoneLastSteps`)."""

from __future__ import annotations

from sqlalchemy.orm import Session, sessionmaker

from service.metrics import ServiceMetrics
from service.policies.cache import PolicyCache
from service.zones import repository as repo


def in_band(temperature_violation: float | None, humidity_violation: float | None) -> bool | None:
    """Whether a step was inside every SLA band; None when no band was judged."""
    if temperature_violation is None and humidity_violation is None:
        return None
    return (temperature_violation or 0.0) <= 0 and (humidity_violation or 0.0) <= 0


def seed_last_steps(metrics: ServiceMetrics, sessions: sessionmaker[Session], cache: PolicyCache) -> int:
    """Start every live zone's last-step age from its newest stored step (a zone that went silent before a
    restart keeps its age instead of vanishing), and export only zones the cache holds (an archived zone's
    series go when the cache drops it). Returns the number of zones seeded."""
    last = metrics.zone_last_steps
    last.live = cache.holds
    with sessions() as s:
        steps = repo.last_steps(s)
        for step in steps:
            last.seen(
                metrics.zone(step.zone_id),
                step.received_at,
                in_band(step.temperature_violation, step.humidity_violation),
            )
    return len(steps)
