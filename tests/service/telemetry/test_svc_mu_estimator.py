"""The server-unit estimate (service.telemetry.server_units) and its regeneration policy on plants that do not follow the artefact's model.

The plant of issue 11: server power nearly proportional to utilisation (no idle floor) and rising 6.7 %/K
with the inlet (zone) temperature, which made the old ratio estimator swing 98..144 around a true 120 and
regenerate 279 times in 30 days. Samples every 15 minutes, as a BMS posts them, through the same bucket
sums the service stores.
"""

from __future__ import annotations

import math

import numpy as np

from service.telemetry.power_line import Bucket, fit_power_line, n_eff
from service.telemetry.server_units import (
    PowerModel,
    RegenerationPolicy,
    ServerUnitEstimate,
    decide,
    estimate,
)

MODEL = PowerModel(0.5, 1.0)  # the committed artefacts' model: 0.5 kW idle, 1.0 kW peak per unit
POLICY = RegenerationPolicy(threshold=3.0, z=3.0, sustain_s=1800.0, dwell_s=6 * 3600.0)
STEP = 900.0
BUCKET = 300.0


def plant_samples(
    days: float, seed: int, units: float, install_at_day: float | None = None, extra: float = 35.0
):
    """(t, it_power kW, utilisation, zone temperature C): diurnal + bursty load, PI-held zone with noise."""
    rng = np.random.default_rng(seed)
    n = int(days * 86400 / STEP)
    t = 1.7e9 + STEP * np.arange(n)
    hours = (t - t[0]) / 3600.0
    u = 0.62 + 0.2 * np.cos(2 * np.pi * (hours % 24 - 15) / 24) + rng.normal(0, 0.03, n)
    u += 0.12 * (rng.random(n) < 0.1)
    u = np.clip(u, 0.35, 0.95)
    tz = 24.5 + 0.3 * np.sin(2 * np.pi * hours / 24) + rng.normal(0, 0.1, n)
    n_units = np.full(n, units)
    if install_at_day is not None:
        n_units[hours >= 24 * install_at_day] += extra
    p = n_units * 1.0 * u * (1 + 0.067 * (tz - 20.0)) / (1 + 0.067 * 4.5)  # 1 kW per unit at 24.5 C
    p *= 1 + rng.normal(0, 0.005, n)
    return t, p, u, tz


def run(t, p, u, tz, active: float, low: float = 100.0, high: float = 150.0):
    """Feed the samples bucket by bucket; returns (estimates, regeneration times, final active)."""
    buckets: dict[float, list[float]] = {}
    pending, last, regen, ests = None, None, [], []
    for ti, pi, ui, zi in zip(t, p, u, tz, strict=True):
        b = math.floor(ti / BUCKET) * BUCKET
        acc = buckets.setdefault(b, [0, 0.0, 0.0, 0.0, 0.0])
        acc[0] += 1
        acc[1] += pi
        acc[2] += ui
        acc[3] += MODEL.per_unit_kw(ui)
        acc[4] += zi
        rows = [Bucket(k, int(v[0]), v[1], v[2], v[3], v[4]) for k, v in buckets.items() if k > b - 86400]
        est = estimate(rows, b + BUCKET, 86400.0, MODEL)
        if est is None:
            continue
        ests.append(est)
        d = decide(est, active, low, high, ti, pending, last, POLICY)
        pending = d.pending_since
        if d.regenerate_to is not None:
            active, last = d.regenerate_to, ti
            regen.append(ti)
    return ests, regen, active


def test_stationary_proportional_plant_regenerates_rarely():  # 10 days; 30 days measured: 0
    t, p, u, tz = plant_samples(days=10, seed=1, units=120.0)
    ests, regen, active = run(t, p, u, tz, active=120.0)
    late = np.array([e.server_units for e in ests[96:]])  # after the first day's window has filled
    assert abs(np.mean(late) - 120.0) < 2.0, np.mean(late)
    assert late.max() - late.min() < 8.0, (late.min(), late.max())  # the ratio estimator swung 98..144
    assert len(regen) <= 2, len(regen)  # 10 days; the bar is a few per day, this plant needs none
    assert abs(active - 120.0) <= 3.0


def test_old_ratio_estimator_swings_on_that_plant():
    """The failure this replaces, measured on the same samples: the ratio to the artefact's model."""
    t, p, u, _ = plant_samples(days=3, seed=1, units=120.0)
    hourly = [
        p[i : i + 4].sum() / sum(MODEL.per_unit_kw(x) for x in u[i : i + 4]) for i in range(96, len(t) - 4, 4)
    ]
    assert max(hourly) - min(hourly) > 30.0


def test_a_real_installation_of_35_servers_is_picked_up():
    t, p, u, tz = plant_samples(days=4, seed=2, units=110.0, install_at_day=2.0, extra=35.0)
    _, regen, active = run(t, p, u, tz, active=110.0)
    assert abs(active - 145.0) <= 4.0, active
    assert 1 <= len(regen) <= 3, len(regen)
    first = (regen[0] - t[0]) / 3600.0 - 48.0
    # the rescale check: three new samples and the 30-minute sustain, not hours of a fresh fit
    assert first <= 1.0, f"picked up {first:.1f} h after the installation"


def test_outside_envelope_is_flagged_and_only_the_edge_used():
    est = ServerUnitEstimate(190.0, 1.0, "regression", 86400.0, 288, 0.1)
    d = decide(est, 150.0, 100.0, 150.0, 1e6, None, None, POLICY)
    assert d.status == "outside_envelope" and d.regenerate_to is None  # already at the edge: nothing to do
    d = decide(est, 120.0, 100.0, 150.0, 1e6, 1e6 - 3600, None, POLICY)
    assert d.status == "outside_envelope" and d.regenerate_to == 150.0


def test_hysteresis_and_dwell():
    est = ServerUnitEstimate(130.0, 1.0, "regression", 86400.0, 288, 0.3)
    d = decide(est, 120.0, 100.0, 150.0, 1000.0, None, None, POLICY)
    assert d.regenerate_to is None and d.pending_since == 1000.0  # not yet sustained
    d = decide(est, 120.0, 100.0, 150.0, 1000.0 + 1800, 1000.0, 0.0, POLICY)
    assert d.regenerate_to is None  # sustained, but within the dwell of a regeneration at t=0
    d = decide(est, 120.0, 100.0, 150.0, 6 * 3600.0, 1000.0, 0.0, POLICY)
    assert d.regenerate_to == 130.0
    # 10 units off but 3 x 5 = 15 of doubt
    unsure = ServerUnitEstimate(130.0, 5.0, "regression", 3600.0, 12, 0.3)
    d = decide(unsure, 120.0, 100.0, 150.0, 1e5, 0.0, None, POLICY)
    assert d.regenerate_to is None and d.status == "uncertain" and d.pending_since is None


def test_model_following_plant_is_exact():
    rows = [Bucket(300.0 * i, 3, 3 * 130 * (0.5 + 0.5 * u), 3 * u, 3 * MODEL.per_unit_kw(u), None)
            for i, u in enumerate(np.linspace(0.3, 0.9, 40))]  # fmt: skip
    est = estimate(rows, 300.0 * 40, 86400.0, MODEL)
    assert est is not None and est.method == "regression"
    assert abs(est.server_units - 130.0) < 1e-6 and abs(est.idle_fraction - 0.5) < 1e-6


def test_the_shared_power_line_fit():
    """One fit (service.telemetry.power_line) for both estimates: the server-unit estimate's c term, the
    plant-context estimate's c + d u term, the same refusals and one n_eff."""
    u = 0.3 + 0.6 * (np.arange(48) % 12) / 11
    t = 22.0 + 2.0 * np.sin(np.arange(48) / 5.0)
    rows = [Bucket(900.0 * i, 2, 2 * (10 + 100 * ui + (3 + 4 * ui) * (ti - 22)), 2 * ui, 0.0, 2 * ti)
            for i, (ui, ti) in enumerate(zip(u, t, strict=True))]  # fmt: skip
    full = fit_power_line(rows, utilisation_slope=True)
    assert not isinstance(full, str) and full.t_mean is not None
    h = full.t_mean - 22.0  # the line restated about the window's mean temperature
    want = [10 + 3 * h, 100 + 4 * h, 3, 4]
    assert np.allclose(full.coef, want, rtol=1e-9) and full.s2 < 1e-18 and full.t_max == max(t)
    line = fit_power_line(rows, utilisation_slope=False)
    assert not isinstance(line, str) and len(line.coef) == 3  # no d term: a misfit, with a residual
    assert line.s2 > 1e-3
    flat = [Bucket(x.start, x.n, x.it_power_sum, x.utilisation_sum, 0.0, 2 * 22.0) for x in rows]
    no_spread = fit_power_line(flat, utilisation_slope=True)  # zone temperature constant: no inlet terms
    assert not isinstance(no_spread, str) and len(no_spread.coef) == 2 and no_spread.t_mean is None
    assert fit_power_line(rows[:7], utilisation_slope=True) == "7 buckets (need 8)"
    still = [Bucket(x.start, x.n, x.it_power_sum, 2 * 0.5, 0.0, None) for x in rows]
    assert str(fit_power_line(still, utilisation_slope=False)).startswith("utilisation spread 0.000 < 0.03")
    # n_eff: one independent bucket per hour, at least 2, at most the buckets
    assert (n_eff(48, 0.0), n_eff(48, 47 * 900.0), n_eff(4, 86400.0)) == (2.0, 47 * 0.25 + 1.0, 4.0)
