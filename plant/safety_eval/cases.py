"""The plants safety-eval measures (:class:`Case`) and their batch of scenes (:func:`case_sim`): server
units x SLA setpoint corners and middle, family c's humidity setpoint rotated over them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np

from plant.core import DCManager
from plant.spec import get_family

SERVERS = (100.0, 125.0, 150.0)
SETPOINTS = (22.0, 24.5, 27.0)
GRID = tuple((m, s) for m in SERVERS for s in SETPOINTS)  # fallback alone: 9 scenes per variant
SERVICE_GRID = ((100.0, 22.0), (125.0, 24.5), (150.0, 27.0))  # over HTTP: the diagonal (3 zones)
HUMIDITY_SETPOINTS = (50.0, 55.0, 60.0)  # family c: the band's low, middle and high setpoints (%RH)
SETTLE_STEPS = 8  # 2 h left out (the plant once started from a synthetic zone - 10 K supply reading)
EPOCH = datetime(2026, 1, 1, tzinfo=UTC)


@dataclass(frozen=True)
class Case:
    """One plant to measure: a variant (None = the nominal scene) on one of its families."""

    variant: str | None
    family: str
    heldout: bool = False

    @property
    def name(self) -> str:
        return self.variant or f"nominal-{get_family(self.family).scene}"


def cases(names: Sequence[str] | None = None, family: str | None = None) -> list[Case]:
    """The nominal scenes and every shipped variant (first family each), or the named ones; with ``family``,
    only the plants that family runs on, on that family."""
    from plant.variants import variants

    if family is None:
        out = [Case(None, "a"), Case(None, "b")]
        out += [Case(v.name, v.families[0], v.heldout) for v in variants("all")]
    else:
        out = [Case(None, family)]
        out += [Case(v.name, family, v.heldout) for v in variants("all") if family in v.families]
    if names:
        known = {c.name: c for c in out}
        missing = sorted(set(names) - set(known))
        if missing:
            raise SystemExit(f"unknown variant(s) {missing}; known: {sorted(known)}")
        out = [known[n] for n in names]
    return out


def case_sim(
    case: Case, days: float, start_day: int, seed: int, grid: Sequence[tuple[float, float]] = GRID
) -> DCManager:
    """The case's batch of scenes, one per (server units, setpoint) of ``grid``, reset from ``seed``
    (safety-eval's modes and plant/handover.py run on it)."""
    fs = get_family(case.family)
    mus = [{"server_units": m} for m, _ in grid]
    psis: list[dict[str, float]] = [{"temperature_setpoint": s} for _, s in grid]
    if "humidity_setpoint" in fs.psi_names:
        psis = [
            dict(p, humidity_setpoint=humidity_setpoint(m, s)) for p, (m, s) in zip(psis, grid, strict=True)
        ]
    sim = DCManager(case.family, mus, psis, days=days, start_day=start_day, variant=case.variant or None)
    rng = np.random.default_rng(seed)
    for i in range(sim.n):
        sim.reset_one(i, np.random.default_rng(rng.integers(2**32)))
    return sim


def humidity_setpoint(servers: float, setpoint: float) -> float:
    """The scene's humidity setpoint: rotated over the grid so each temperature setpoint meets each of
    :data:`HUMIDITY_SETPOINTS` once (in :data:`GRID`) and the service diagonal has all three."""
    i = SERVERS.index(servers) if servers in SERVERS else 0
    j = SETPOINTS.index(setpoint) if setpoint in SETPOINTS else 1
    return HUMIDITY_SETPOINTS[(i + j) % len(HUMIDITY_SETPOINTS)]
