"""Workload schedules: the seeded bursty AI workload, or a scene's step load schedule.

Bursty (the default): a diurnal pattern plus training/inference job bursts. Steps (`StepLoad`, a scene's
room `workload:` section): utilisation held at fixed levels that change at fixed hours of the day (a batch
shift pattern, e.g. 0.5 -> 0.75 -> 1.0 and back), plus seeded batch-job starts that add a fixed
utilisation for a fixed number of hours; every change falls on a 15-minute step boundary and is exact (no
noise), so a step of up to 0.5 lands inside one control step.

Either schedule is per 15-minute step and known in advance (a scheduler's job queue), so the next step's
value is observable (`workload_next`), as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise
from typing import Any

import numpy as np

STEPS_PER_HOUR = 4


@dataclass(frozen=True)
class WorkloadConfig:
    """Parameters of the utilisation process (fractions of peak server power)."""

    base_low: float = 0.55
    base_high: float = 0.65
    diurnal_amplitude_low: float = 0.05
    diurnal_amplitude_high: float = 0.10
    peak_hour: float = 15.0
    weekend_drop: float = 0.04
    burst_rate_per_hour: float = 0.12
    burst_mean_hours: float = 3.0
    burst_intensity_low: float = 0.06
    burst_intensity_high: float = 0.18
    noise_std: float = 0.015
    noise_corr: float = 0.8
    floor: float = 0.40
    ceiling: float = 0.92


def workload_schedule(
    rng: np.random.Generator, n_steps: int, start_hour: float, cfg: WorkloadConfig | None = None
) -> np.ndarray:
    """Utilisation in [floor, ceiling] for n_steps 15-minute steps starting at `start_hour` of the year."""
    cfg = cfg or WorkloadConfig()
    t_h = start_hour + np.arange(n_steps) / STEPS_PER_HOUR
    base = rng.uniform(cfg.base_low, cfg.base_high)
    amp = rng.uniform(cfg.diurnal_amplitude_low, cfg.diurnal_amplitude_high)
    u = base + amp * np.cos(2.0 * np.pi * (t_h % 24.0 - cfg.peak_hour) / 24.0)
    weekday = (t_h // 24.0).astype(np.int64) % 7
    u -= cfg.weekend_drop * (weekday >= 5)
    # Poisson job arrivals with exponential durations, each adding a rectangular burst.
    hours = n_steps / STEPS_PER_HOUR
    n_jobs = rng.poisson(cfg.burst_rate_per_hour * hours)
    starts = rng.uniform(0.0, n_steps, n_jobs)
    durations = np.maximum(2.0, rng.exponential(cfg.burst_mean_hours * STEPS_PER_HOUR, n_jobs))
    intensity = rng.uniform(cfg.burst_intensity_low, cfg.burst_intensity_high, n_jobs)
    idx = np.arange(n_steps)
    for s, d, a in zip(starts, durations, intensity, strict=True):
        u += a * ((idx >= s) & (idx < s + d))
    # AR(1) measurement-scale noise.
    eps = rng.normal(0.0, cfg.noise_std, n_steps)
    noise = np.empty(n_steps)
    acc = 0.0
    for i in range(n_steps):
        acc = cfg.noise_corr * acc + eps[i]
        noise[i] = acc
    return np.clip(u + noise, cfg.floor, cfg.ceiling)


class WorkloadError(ValueError):
    """A malformed `workload:` section; the message names the field."""


@dataclass(frozen=True)
class StepLoad:
    """A step load schedule: `levels[j]` from hour-of-day `hours[j]` until the next (the last wraps to the
    first), plus Poisson batch jobs (`batch_jobs_per_day`) adding `batch_utilisation` for `batch_hours`,
    starting on step boundaries; the total is clipped to [0, 1]."""

    hours: tuple[float, ...]
    levels: tuple[float, ...]
    batch_jobs_per_day: float = 0.0
    batch_utilisation: float = 0.25
    batch_hours: float = 2.0


# field -> (unit, low, high) of the numeric fields of a `workload:` section
_STEP_FIELDS = {
    "batch_jobs_per_day": ("1/day", 0.0, 24.0),
    "batch_utilisation": ("1", 0.0, 1.0),
    "batch_hours": ("h", 0.25, 24.0),
}


def _item(node: dict, key: str, unit: str, path: str) -> Any:
    item = node[key]
    if not isinstance(item, dict) or set(item) != {"value", "unit"}:
        raise WorkloadError(f"{path}.{key}: expected a mapping {{value, unit: {unit!r}}}, got {item!r}")
    if str(item["unit"]) != unit:
        raise WorkloadError(f"{path}.{key}: unit {item['unit']!r} is not the expected {unit!r}")
    return item["value"]


def _on_step(x: float) -> bool:
    return abs(x * STEPS_PER_HOUR - round(x * STEPS_PER_HOUR)) < 1e-9


def parse_step_load(node: Any, path: str) -> StepLoad | None:
    """A room's `workload:` section: None when absent or `profile: bursty`, else the validated StepLoad."""
    if node is None or node == {}:
        return None
    if not isinstance(node, dict):
        raise WorkloadError(f"{path}: expected a mapping")
    known = {"profile", "step_hours", "step_levels", *_STEP_FIELDS}
    unknown = sorted(set(node) - known)
    if unknown:
        raise WorkloadError(f"{path}: unknown field(s) {unknown}; valid fields are {sorted(known)}")
    profile = _item(node, "profile", "profile", path) if "profile" in node else "steps"
    if profile not in ("bursty", "steps"):
        raise WorkloadError(f"{path}.profile: {profile!r} is not one of ['bursty', 'steps']")
    if profile == "bursty":
        return None
    for key in ("step_hours", "step_levels"):
        if key not in node:
            raise WorkloadError(f"{path}.{key}: missing (a step profile needs step_hours and step_levels)")
    hours = _item(node, "step_hours", "h", path)
    levels = _item(node, "step_levels", "1", path)
    if not isinstance(hours, list) or not isinstance(levels, list) or len(hours) != len(levels) or not hours:
        raise WorkloadError(f"{path}.step_hours: expected two lists of equal length >= 1 (hours and levels)")
    try:
        h = tuple(float(x) for x in hours)
        lv = tuple(float(x) for x in levels)
    except (TypeError, ValueError):
        raise WorkloadError(f"{path}.step_hours: hours and levels must be numbers") from None
    if h[0] != 0.0 or any(b <= a for a, b in pairwise(h)) or h[-1] >= 24.0:
        raise WorkloadError(f"{path}.step_hours: expected ascending hours of the day from 0 (< 24), got {h}")
    if not all(_on_step(x) for x in h):
        raise WorkloadError(f"{path}.step_hours: every hour must fall on a 15-minute step boundary, got {h}")
    if not all(0.0 <= x <= 1.0 for x in lv):
        raise WorkloadError(f"{path}.step_levels: utilisation must lie in [0, 1], got {lv}")
    extra: dict[str, float] = {}
    for key, (unit, lo, hi) in _STEP_FIELDS.items():
        if key in node:
            x = float(_item(node, key, unit, path))
            if not lo <= x <= hi:
                raise WorkloadError(f"{path}.{key}: value {x:g} {unit} outside [{lo:g}, {hi:g}]")
            extra[key] = x
    out = StepLoad(hours=h, levels=lv, **extra)
    if not _on_step(out.batch_hours):
        raise WorkloadError(f"{path}.batch_hours: must be a whole number of 15-minute steps")
    return out


def step_schedule(rng: np.random.Generator, n_steps: int, start_hour: float, cfg: StepLoad) -> np.ndarray:
    """Utilisation in [0, 1] of a step load for n_steps 15-minute steps from `start_hour` of the year.

    Step k covers [start + k/4 h, start + (k+1)/4 h); the level that starts at hour H of the day holds from
    the step that starts at H. Draws from `rng` only for the batch jobs (their count, starts)."""
    k = np.arange(n_steps)
    hod = (start_hour + k / STEPS_PER_HOUR) % 24.0
    j = np.searchsorted(np.asarray(cfg.hours), hod + 1e-9, side="right") - 1
    u = np.asarray(cfg.levels)[j]
    if cfg.batch_jobs_per_day > 0.0:
        n_jobs = rng.poisson(cfg.batch_jobs_per_day * n_steps / (24.0 * STEPS_PER_HOUR))
        starts = rng.integers(0, n_steps, n_jobs)
        length = round(cfg.batch_hours * STEPS_PER_HOUR)
        for s in starts:
            u = u + cfg.batch_utilisation * ((k >= s) & (k < s + length))
    return np.clip(u, 0.0, 1.0)
