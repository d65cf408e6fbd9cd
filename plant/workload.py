"""Seeded, bursty AI workload schedule: a diurnal pattern plus training/inference job bursts.

The schedule is per 15-minute step and known in advance (a scheduler's job queue), so the next step's value is
observable, as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass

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
