"""The fallback law's humidity unit on zone 2 (family c), fallback alone: it holds the humidity band with no
steady offset at low and high humidity setpoints on the most humid training plant, does not wind up at
saturation, starts bumplessly, and does not oscillate (2-hour peak-to-peak of the zone RH). Held-out
plants are not used here."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest

from plant.controllers import FallbackController
from plant.core import STEPS_PER_DAY, DCManager
from plant.safety_eval import BARS, swing
from policy_artefact.fallback_law import ActionLayout, FallbackState, FallbackTuning, LawInputs, fallback_step

SETTLE = 8  # the simulator's synthetic start, as safety-eval leaves it out


def _run(
    variant: str | None,
    grid: Sequence[tuple[float, float]],
    days: float,
    tuning: FallbackTuning | None = None,
    change: tuple[int, float] | None = None,
) -> dict[str, np.ndarray]:
    """Fallback alone on family c, one scene per (temperature, humidity setpoint), 125 servers; ``change`` =
    (step, new humidity setpoint) applied to every scene."""
    psis = [{"temperature_setpoint": t, "humidity_setpoint": h} for t, h in grid]
    sim = DCManager(
        "c", [{"server_units": 125.0}] * len(grid), psis, days=days, start_day=180, variant=variant
    )
    rng = np.random.default_rng(0)
    for i in range(sim.n):
        sim.reset_one(i, np.random.default_rng(rng.integers(2**32)))
    ctl = FallbackController(sim.spec, tuning)
    h = ctl.layout.humidity_unit
    rec: dict[str, list[np.ndarray]] = {"rh": [], "hv": [], "t": [], "tv": [], "cmd": []}
    for k in range(sim.episode_steps):
        if change is not None and k == change[0]:
            for i, (t, _) in enumerate(grid):
                sim.set_psi(i, {"temperature_setpoint": t, "humidity_setpoint": change[1]})
        a = ctl.act_batch(sim.physical_obs(), sim.psi_arrays)
        sim.set_actions(a)
        m = sim.step()
        rec["rh"].append(m["zone_relative_humidity"])
        rec["hv"].append(m["humidity_violation"])
        rec["t"].append(m["zone_air_temperature"])
        rec["tv"].append(m["temperature_violation"])
        rec["cmd"].append(a[:, h])
    return {k: np.array(v) for k, v in rec.items()}


@pytest.mark.parametrize(
    ("setpoint", "temps"),
    [(52.0, (24.5, 27.0)), (58.0, (22.0, 24.5, 27.0))],
    ids=["low-52", "high-58"],
)
def test_fallback_holds_the_humidity_band_without_offset_on_the_most_humid_plant(setpoint, temps):
    r = _run("z2-heavy-humid", [(t, setpoint) for t in temps], days=4.0)
    rh, hv, tv = r["rh"][SETTLE:], r["hv"][SETTLE:], r["tv"][SETTLE:]
    after_day1 = rh[STEPS_PER_DAY:]
    # the proportional law sat 5-6 %RH above a 52 %RH setpoint here (mean 0.6-1.3 %RH outside the band)
    assert np.all(np.abs(after_day1.mean(axis=0) - setpoint) <= 0.5), after_day1.mean(axis=0)
    assert hv.mean() <= 0.01 and hv.max() <= 0.5, (hv.mean(), hv.max())
    mean, worst, sw = BARS["fallback"]  # temperature: the fallback's bars still hold
    assert tv.mean() <= mean and tv.max() <= worst
    assert max(swing(r["t"][SETTLE:, j], skip_steps=STEPS_PER_DAY) for j in range(len(temps))) <= sw
    # no oscillation: RH peak-to-peak in any 2 h after day 1 stays at the daily load's drift
    assert max(swing(rh[:, j], skip_steps=STEPS_PER_DAY) for j in range(len(temps))) <= 3.0


def test_the_rh_swing_measure_fails_an_over_tuned_humidity_loop_and_passes_the_default():
    grid = [(27.0, 55.0)]  # the warm room: the humidity unit's largest effect per unit command
    hot = FallbackTuning(humidity_gain=0.12, humidity_damping=0.1)
    unstable = swing(_run("z2-heavy-humid", grid, 2.0, hot)["rh"][SETTLE:, 0], skip_steps=STEPS_PER_DAY)
    stable = swing(_run("z2-heavy-humid", grid, 2.0)["rh"][SETTLE:, 0], skip_steps=STEPS_PER_DAY)
    assert unstable > 3.0 > stable, (unstable, stable)


def test_no_windup_at_saturation_then_a_raised_setpoint_is_reached_without_undershoot():
    # 22 C at 50 %RH on the most humid plant needs more than the full command (capacity-limited): the
    # command sits at 1 for a day; raised to 60 %RH it must leave saturation at once (velocity form: the
    # applied command is the only state) and settle into the new band without overshooting below it.
    change = SETTLE + STEPS_PER_DAY
    r = _run("z2-heavy-humid", [(22.0, 50.0)], days=2.5, change=(change, 60.0))
    cmd, rh = r["cmd"][:, 0], r["rh"][:, 0]
    assert np.all(cmd[change - 8 : change] >= 0.99)  # saturated before the change
    assert cmd[change] <= 0.8 and cmd[change + 3] < cmd[change]  # leaves saturation in the first step
    assert rh[change:].min() >= 55.0  # never below the new band (60 +- 5)
    assert abs(rh[change + STEPS_PER_DAY // 2 :].mean() - 60.0) <= 0.5  # settled half a day later


def test_first_humidity_step_is_bumpless_and_integral():
    layout = ActionLayout.build(
        ["supply_air_temperature_setpoint", "airflow_fraction", "dehumidifier_command"],
        [12, 0.3, -1],
        [28, 1, 1],
        [18, 1, 0],
    )
    t = FallbackTuning()
    x = LawInputs(
        zone_temperature=24.0, temperature_setpoint=24.25, zone_humidity=57.0, humidity_setpoint=55.0
    )
    out, st = fallback_step(x, FallbackState(np.array([18.0, 1.0, 0.4])), layout)
    assert out[2] == pytest.approx(0.4 + t.humidity_gain * 2.0)  # from the last applied value, no P kick
    assert float(st.humidity_error) == pytest.approx(2.0)
    x2 = LawInputs(
        zone_temperature=24.0, temperature_setpoint=24.25, zone_humidity=56.0, humidity_setpoint=55.0
    )
    out2, _ = fallback_step(x2, st, layout)
    assert out2[2] == pytest.approx(out[2] + t.humidity_gain * 1.0 - t.humidity_damping * 1.0)
    # a constant error keeps moving the command (integral action): no steady offset is needed to hold it
    s = st
    for _ in range(200):
        o, s = fallback_step(x, s, layout)
    assert o[2] == 1.0  # clamped at the actuator limit, and nothing beyond it is remembered
    o, s = fallback_step(LawInputs(24.0, 24.25, zone_humidity=54.0, humidity_setpoint=55.0), s, layout)
    assert o[2] < 1.0
