"""What the safety layer needs of an artefact, derived once per artefact (:meth:`ArtefactConstants.of`).

The only place in the safety package that reads the artefact's manifest (typed fields: ``observations``'
units, ``control_roles``, ``sla``): the guards see these typed constants, and build them from plain lists in
their unit tests (:meth:`ArtefactConstants.build`), no artefact folder needed.
"""

from __future__ import annotations

import threading
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from policy_artefact import Artefact
from policy_artefact.fallback_law import ActionLayout
from policy_artefact.roles import DEFAULT_ROLES, control_roles


@dataclass(frozen=True)
class Band:
    """One SLA band of the zone: reading name, the interval and how far outside it the reading is."""

    reading: str
    low: float
    high: float

    def violation(self, x: float | None) -> float | None:
        return None if x is None else max(0.0, x - self.high, self.low - x)

    def inside_by(self, x: float | None, margin: float) -> bool:
        return x is not None and self.low + margin <= x <= self.high - margin


@dataclass(frozen=True)
class BandSource:
    """Where one SLA band comes from: the reading it judges, the psi setpoint and the half-width."""

    reading: str
    setpoint: str
    width: float | None  # the manifest's SLA half-width; None: the family has no such band
    observed: bool  # the family observes ``reading``

    def band(self, psi: Mapping[str, float]) -> Band | None:
        """The zone's band for its psi: setpoint +- width; None without a setpoint, band or reading."""
        sp = psi.get(self.setpoint)
        if sp is None or self.width is None or not self.observed:
            return None
        return Band(self.reading, sp - self.width, sp + self.width)


@dataclass(frozen=True)
class ArtefactConstants:
    """Observation bounds and units, control roles, the action layout and the SLA band sources."""

    family: str
    obs_names: tuple[str, ...]
    obs_set: frozenset[str]
    obs_mid: np.ndarray  # bound mid-points: what an unusable reading is held at in the policy's input
    obs_low: list[float]  # Python floats: the per-step arithmetic runs on floats
    obs_high: list[float]
    obs_units: tuple[str, ...]
    action_names: tuple[str, ...]
    act_low: list[float]
    act_high: list[float]
    roles: dict[str, str]
    layout: ActionLayout
    temperature_band: BandSource
    humidity_band: BandSource

    @classmethod
    def build(
        cls,
        obs_names: Sequence[str],
        obs_low: Sequence[float] | np.ndarray,
        obs_high: Sequence[float] | np.ndarray,
        obs_units: Sequence[str],
        action_names: Sequence[str],
        act_low: Sequence[float] | np.ndarray,
        act_high: Sequence[float] | np.ndarray,
        act_conservative: Sequence[float] | np.ndarray,
        sla: Mapping[str, Any],
        roles: Mapping[str, str] = DEFAULT_ROLES,
        family: str = "",
    ) -> ArtefactConstants:
        low, high = np.asarray(obs_low, dtype=np.float64), np.asarray(obs_high, dtype=np.float64)
        names, r = tuple(obs_names), dict(roles)

        def band(reading: str, setpoint: str, width: str) -> BandSource:
            w = sla.get(r[width])
            return BandSource(r[reading], r[setpoint], None if w is None else float(w), r[reading] in names)

        a_low, a_high = np.asarray(act_low, dtype=np.float64), np.asarray(act_high, dtype=np.float64)
        return cls(
            family,
            names,
            frozenset(names),
            0.5 * (low + high),
            low.tolist(),
            high.tolist(),
            tuple(obs_units),
            tuple(action_names),
            a_low.tolist(),
            a_high.tolist(),
            r,
            ActionLayout.build(list(action_names), a_low, a_high, act_conservative, r),
            band("zone_temperature", "temperature_setpoint", "temperature_band"),
            band("zone_humidity", "humidity_setpoint", "humidity_band"),
        )

    @classmethod
    def of(cls, art: Artefact) -> ArtefactConstants:
        """The artefact's constants, computed once while it lives (see :class:`_Cache`)."""
        return _CACHE.get(art)

    @classmethod
    def _derive(cls, art: Artefact) -> ArtefactConstants:
        m = art.manifest
        return cls.build(
            art.obs_names,
            art.obs_low,
            art.obs_high,
            [o.unit for o in m.observations],
            art.action_names,
            art.act_low,
            art.act_high,
            art.act_conservative,
            m.sla.by_name,
            control_roles(m.control_roles),
            art.family,
        )


class _Cache:
    """Constants by artefact identity (``Artefact`` hashes by identity): a weak key, so an entry goes with
    its artefact (a reused ``id()`` never finds another artefact's entry, and reloads do not grow it)."""

    def __init__(self) -> None:
        self._by_artefact: weakref.WeakKeyDictionary[Artefact, ArtefactConstants] = (
            weakref.WeakKeyDictionary()
        )
        self._lock = threading.Lock()

    def get(self, art: Artefact) -> ArtefactConstants:
        hit = self._by_artefact.get(art)
        if hit is not None:
            return hit
        consts = ArtefactConstants._derive(art)
        with self._lock:
            self._by_artefact[art] = consts
        return consts

    def __len__(self) -> int:
        return len(self._by_artefact)


_CACHE = _Cache()
