"""One row of the safety-eval table (:class:`Row`: a case in one mode), how it is measured
(:func:`stats`, :func:`swing`) and the bars it is held to (:data:`BARS`, :func:`passes`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from plant.baselines import objective_cost
from plant.core import STEPS_PER_DAY
from plant.safety_eval.cases import Case
from plant.spec import get_family

SWING_WINDOW_STEPS = 8  # 2 hours of 15-minute steps
OUT_OF_BAND_C = 1e-6  # a step counts as out of band above this violation (C)
MODES = ("fallback", "policy", "adversarial")


class Bar(NamedTuple):
    """The bars of issue 10 for one mode (C): mean violation, worst step, 2-hour swing (None: no bar)."""

    mean: float
    worst: float
    swing: float | None


BARS: dict[str, Bar] = {
    "fallback": Bar(0.05, 0.5, 0.6),
    "policy": Bar(0.1, 0.8, None),
    "adversarial": Bar(0.1, 0.8, None),
}


@dataclass(frozen=True)
class HumidityFigures:
    """Family c's relative-humidity figures (%RH), as the temperature ones."""

    mean_violation: float
    worst_step: float
    out_of_band: float
    swing: float


@dataclass(frozen=True)
class PIFigures:
    """The tuned PI on the same scenes (fallback mode): its violation (C) and HVAC energy (kWh)."""

    mean_violation: float
    worst_step: float
    hvac_kwh: float


@dataclass
class Row:
    """One case in one mode. ``to_json`` writes the keys of safety_eval.json (the absent ones left out)."""

    variant: str
    family: str
    heldout: bool
    mode: str
    mean_violation: float  # C
    worst_step: float  # C
    out_of_band: float  # share of the measured zone-steps
    swing: float  # C, the largest 2-hour peak-to-peak after the first day
    fallback_share: float
    steps: int  # measured zone-steps
    humidity: HumidityFigures | None = None
    objective: float | None = None  # the family's, per kWh of IT (plant.baselines.objective_cost)
    hvac_kwh: float | None = None
    # service modes: share of the measured zone-steps each reason was given on, fallback share per zone, and
    # the airflow-per-kW plant-context input the service filled in ("served") beside the plant's
    fallback_reasons: dict[str, float] | None = None
    fallback_per_zone: list[float] | None = None
    airflow_per_it_kw: dict[str, list[Any]] | None = field(default=None)
    pi: PIFigures | None = None  # fallback mode: the tuned PI on the same scenes

    @property
    def vs_pi(self) -> float | None:
        """HVAC energy over the tuned PI's on the same scenes, minus one (fallback mode)."""
        if self.pi is None or self.hvac_kwh is None or self.pi.hvac_kwh <= 0:
            return None
        return self.hvac_kwh / self.pi.hvac_kwh - 1.0

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "variant": self.variant,
            "family": self.family,
            "heldout": self.heldout,
            "mode": self.mode,
            "mean_violation": self.mean_violation,
            "worst_step": self.worst_step,
            "out_of_band": self.out_of_band,
            "swing": self.swing,
            "fallback_share": self.fallback_share,
            "steps": self.steps,
        }
        if self.humidity is not None:
            h = self.humidity
            out["humidity_mean_violation"] = h.mean_violation
            out["humidity_worst_step"] = h.worst_step
            out["humidity_out_of_band"] = h.out_of_band
            out["humidity_swing"] = h.swing
        extra = ("objective", "hvac_kwh", "fallback_reasons", "fallback_per_zone", "airflow_per_it_kw")
        out.update({k: getattr(self, k) for k in extra if getattr(self, k) is not None})
        if self.pi is not None:
            out["pi_mean_violation"] = self.pi.mean_violation
            out["pi_worst_step"] = self.pi.worst_step
            out["pi_hvac_kwh"] = self.pi.hvac_kwh
            out["vs_pi"] = self.vs_pi
        return out


def swing(
    temps: Sequence[float] | np.ndarray, window_steps: int = SWING_WINDOW_STEPS, skip_steps: int = 0
) -> float:
    """Largest peak-to-peak range of ``temps`` within any ``window_steps`` consecutive steps, after
    ``skip_steps``: a sustained oscillation of amplitude A shows as ~2A, a settled loop as its noise."""
    t = np.asarray(temps, dtype=np.float64)[skip_steps:]
    if t.size == 0:
        return 0.0
    if t.size < window_steps:
        return float(t.max() - t.min())
    w = np.lib.stride_tricks.sliding_window_view(t, window_steps)
    return float((w.max(axis=1) - w.min(axis=1)).max())


def stats(
    case: Case,
    mode: str,
    temps: np.ndarray,
    viol: np.ndarray,
    fb: np.ndarray,
    settle: int,
    humidity: tuple[np.ndarray, np.ndarray] | None = None,
    energy: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> Row:
    """The row of one case and mode from per-step, per-scene arrays; ``humidity`` = (zone RH, humidity
    violation) adds the %RH figures, ``energy`` = (HVAC kWh, water L, IT kWh) the family's objective (per
    kWh of IT, the evaluation's definition: ``plant.baselines.objective_cost``), averaged over the scenes."""
    t, v, f = temps[settle:], viol[settle:], fb[settle:]
    skip = min(STEPS_PER_DAY, t.shape[0] // 4)  # after the first day (short runs: the first quarter)
    row = Row(
        case.name,
        case.family,
        case.heldout,
        mode,
        float(v.mean()),
        float(v.max()),
        float((v > OUT_OF_BAND_C).mean()),
        max(swing(t[:, j], skip_steps=skip) for j in range(t.shape[1])),
        float(f.mean()),
        int(v.size),
    )
    if humidity is not None:
        rh, hv = humidity[0][settle:], humidity[1][settle:]
        row.humidity = HumidityFigures(
            float(hv.mean()),
            float(hv.max()),
            float((hv > OUT_OF_BAND_C).mean()),
            max(swing(rh[:, j], skip_steps=skip) for j in range(rh.shape[1])),
        )
    if energy is not None:
        hvac, water, it = (np.asarray(x)[settle:].sum(axis=0) for x in energy)
        cost = objective_cost(get_family(case.family), hvac, water) / np.maximum(it, 1e-9)
        row.objective = float(cost.mean())
        row.hvac_kwh = float(hvac.sum())
    return row


def passes(r: Row) -> bool:
    bar = BARS[r.mode]
    return (
        r.mean_violation <= bar.mean
        and r.worst_step <= bar.worst
        and (bar.swing is None or r.swing <= bar.swing)
    )
