"""The safety layer over HTTP: fallback reasons, clamps and rate limits, and what the response says."""

from __future__ import annotations

import json
import time
from types import SimpleNamespace

import numpy as np
import pytest
from svc_testlib import make_zone, obs_a

from policy_artefact.fallback_law import FallbackTuning
from service.actions.safety import clamp_and_limit


def step(c, zone, ts=None, **kw):
    body = {"timestamp": ts if ts is not None else time.time(), "observation": kw.pop("observation", obs_a())}
    body.update(kw)
    r = c.post(  # json.dumps writes NaN/Infinity tokens, as a faulty BMS would
        f"/v1/zones/{zone}/actions", content=json.dumps(body), headers={"content-type": "application/json"}
    )
    assert r.status_code == 200, r.text
    return r.json()


@pytest.fixture(scope="module")
def ic(shared_service):
    admin = shared_service.client("admin")
    for z in ("s1", "s2", "s3", "s4", "s5", "b1", "b2", "b3", "b4"):
        make_zone(admin, z)
    admin.put("/v1/zones/s0", json={"family": "a"})  # no spec
    return shared_service.client("integrator")


@pytest.mark.parametrize(
    ("zone", "obs", "reason"),
    [
        ("b1", obs_a(zone_air_temperature=None), "missing"),
        ("b2", obs_a(it_power=float("nan")), "non_finite"),
        ("b3", obs_a(it_power=float("inf")), "non_finite"),
        ("b4", obs_a(zone_air_temperature=60.0), "out_of_range"),
    ],
)
def test_fallback_on_bad_reading(ic, zone, obs, reason):
    a = step(ic, zone, observation=obs, on_invalid="fallback")
    assert a["mode"] == "fallback" and a["safety"]["fallback"] and a["safety"]["acted"]
    assert a["safety"]["fallback_reasons"] == [reason] and a["safety"]["messages"]
    if reason in ("missing", "out_of_range"):  # no zone temperature to regulate by: the safe side
        assert a["setpoints"]["airflow_fraction"] == 1.0
    else:  # the zone is read: the fan is regulated, down from the safe side (a cold start) by one ramp step
        assert a["setpoints"]["airflow_fraction"] == pytest.approx(1.0 - 0.1 * (1.0 - 0.3))


def test_fallback_stale_and_future(ic):
    a = step(ic, "s2", ts=time.time() - 7200)
    assert a["safety"]["fallback_reasons"] == ["stale"]
    a = step(ic, "s2", ts=time.time() + 3600)
    assert a["safety"]["fallback_reasons"] == ["stale"]


def test_fallback_no_policy(ic):
    a = step(ic, "s0")
    assert (
        a["mode"] == "fallback"
        and a["safety"]["fallback_reasons"] == ["no_policy"]
        and a["policy_id"] is None
    )


def test_rate_limit_in_policy_mode(ic):
    first = step(ic, "s4", observation=obs_a(zone_air_temperature=24.9))
    second = step(
        ic,
        "s4",
        observation=obs_a(zone_air_temperature=23.1, it_power=10, outdoor_dry_bulb=-10, outdoor_wet_bulb=-12),
    )
    ov = second["safety"]["overrides"]
    max_delta = np.array([0.25 * 16, 0.25 * 0.7])
    d = np.abs(np.array([second["setpoints"][k] - first["setpoints"][k] for k in first["setpoints"]]))
    assert np.all(d <= max_delta + 1e-9)
    for o in ov:
        assert o["kind"] in ("rate_limit", "clamp", "envelope")
    assert second["safety"]["acted"] == bool(ov)


def test_clamp_and_limit_unit():
    art = SimpleNamespace(
        act_low=np.array([12.0, 0.3]),
        act_high=np.array([28.0, 1.0]),
        action_names=["supply_air_temperature_setpoint", "airflow_fraction"],
    )

    out, ov = clamp_and_limit(art, np.array([40.0, 0.5]), np.array([20.0, 0.5]), np.array([4.0, 0.175]))
    assert out.tolist() == [24.0, 0.5]
    assert [(o["kind"], o["applied"]) for o in ov] == [("clamp", 28.0), ("rate_limit", 24.0)]


def test_zone_staleness_clock_for_simulated_plants(start_service, sqlite_url, models_dir):
    """DCOPILOT_STALENESS_CLOCK=zone: a plant whose clock runs far ahead of the wall clock is not stale,
    but an observation much older than the zone's newest one is, and it does not move the zone clock back."""
    svc = start_service(sqlite_url, models_dir, DCOPILOT_STALENESS_CLOCK="zone")
    make_zone(svc.client("admin"), "sim")
    ic = svc.client("integrator")
    future = time.time() + 400 * 86400.0  # a simulation a year ahead of the wall clock
    for k in range(3):
        a = step(ic, "sim", ts=future + 900.0 * k)
        assert "stale" not in a["safety"]["fallback_reasons"]
    newest = future + 1800.0
    old = step(ic, "sim", ts=newest - 7200.0)
    assert old["safety"]["fallback_reasons"] == ["stale"]
    assert "older than the zone's newest observation" in old["safety"]["messages"][0]
    a = step(ic, "sim", ts=newest - 600.0)  # within 30 min of the newest: fine again
    assert "stale" not in a["safety"]["fallback_reasons"]


@pytest.mark.parametrize("back", [0.0, 0.5, 1.0])
def test_envelope_pulls_a_zone_past_its_margin_back(back: float):
    """A zone already past the envelope margin (0.1 C inside the band edge): the policy's move must be
    predicted to bring it `envelope_return_fraction` of the way back, counted from the last setpoint (zone =
    supply setpoint + the measured coil rise); with 0 the envelope only forbids drifting further."""
    from pathlib import Path

    import numpy as np

    from policy_artefact.artefact import load_artefact
    from service.actions.safety import SafetyLayer, check_observation
    from service.settings import Settings

    models = Path(__file__).resolve().parents[3] / "models"
    art = load_artefact(models / "a")
    settings = Settings(
        database_url="sqlite://", models_dir=models, envelope_margin_c=0.1, envelope_return_fraction=back
    )
    layer = SafetyLayer(settings)
    lows, highs = art.obs_low.tolist(), art.obs_high.tolist()
    base = {n: 0.5 * (lo + hi) for n, lo, hi in zip(art.obs_names, lows, highs, strict=True)}
    psi = {"temperature_setpoint": 24.0}  # band 23..25: the margin edge is 24.9 C
    proposal = [np.array([18.0, 0.65])]

    def step(t: float, zone: float, supply: float) -> np.ndarray:
        obs = dict(base, zone_air_temperature=zone, supply_air_temperature=supply)
        d = layer.step("z", art, check_observation(art, obs), psi, True, t, t, lambda: proposal[0].copy())
        assert d.controller == "policy", d.reasons
        return d.setpoints

    proposal[0] = step(0.0, 24.0, 18.0)  # the layer's own first setpoint; the policy then holds it
    held = proposal[0].copy()
    out = step(900.0, 25.1, float(held[0]))  # 0.2 C past the margin edge, inside the hand-off margin
    assert out[0] == pytest.approx(held[0] - back * 0.2, abs=1e-9), out
    assert out[1] == pytest.approx(held[1], abs=1e-12)
    # inside the margin the policy's setpoint passes, whatever the fraction
    proposal[0] = out.copy()
    assert step(1800.0, 24.5, float(out[0]))[0] == pytest.approx(out[0], abs=1e-9)


def test_envelope_cools_with_the_chilled_water_when_the_coil_cannot_reach_its_setpoint():
    """Family d (chilled water): a policy asking for 16 C supply air with 18 C chilled water, which the coil
    cannot deliver (supply air measured 20 C). With the zone past the hot margin the supply setpoint alone
    cools nothing, so the chilled-water setpoint steps towards its safe side (7 C) from its last value at
    the fallback law's ramp (one step per two steps: the reading may lag the last); once it has, it holds until the zone is back at its band centre. The tower fan
    (condenser side: chiller power, not coil reach) stays the policy's. On the cool half of the band, or
    with a zone that never went past the margin, the policy's own values pass."""
    from pathlib import Path

    from policy_artefact.artefact import load_artefact
    from service.actions.safety import SafetyLayer, check_observation
    from service.settings import Settings

    models = Path(__file__).resolve().parents[3] / "models"
    art = load_artefact(models / "d")
    names = art.action_names
    chw, fan = names.index("chilled_water_setpoint"), names.index("tower_fan_speed")
    ramp = FallbackTuning().ramp_fraction
    chw_step = ramp * float(art.act_high[chw] - art.act_low[chw])  # 1.2 C per step
    lows, highs = art.obs_low.tolist(), art.obs_high.tolist()
    base = {n: 0.5 * (lo + hi) for n, lo, hi in zip(art.obs_names, lows, highs, strict=True)}
    psi = {"temperature_setpoint": 24.0}  # band 23..25, envelope margin edge 24.8 C
    warm = np.array([16.0, 0.5, 18.0, 0.2])  # the policy's setpoints, held every step
    layer = SafetyLayer(Settings(database_url="sqlite://", models_dir=models))

    def step(t: float, zone: float, supply: float) -> tuple[np.ndarray, list[dict]]:
        obs = dict(base, zone_air_temperature=zone, supply_air_temperature=supply)
        d = layer.step("z", art, check_observation(art, obs), psi, True, t, t, lambda: warm.copy())
        assert d.controller == "policy", d.reasons
        return d.setpoints, d.overrides

    for k in range(12):  # from the safe side to the policy's values (rate limit, envelope), the zone mid-band
        first, _ = step(900.0 * k, 24.0, 23.0)
    assert first.tolist() == pytest.approx(warm.tolist())
    t0 = 900.0 * 12
    out, ov = step(t0, 24.9, 20.0)  # past the margin, supply air 4 C above its setpoint
    assert out[chw] == pytest.approx(18.0 - chw_step)
    assert out[fan] == pytest.approx(0.2)
    assert ("envelope", names[chw]) in {(o["kind"], o["action"]) for o in ov}
    assert names[fan] not in {o["action"] for o in ov}
    # still short on the next step: the reading may not show the last step yet (a lagged sensor), so the
    # step counts from the setpoint before it too, and one step over two steps holds
    out1, _ = step(t0 + 900.0, 24.9, 19.5)
    assert out1[chw] == pytest.approx(out[chw])
    out2, _ = step(t0 + 1800.0, 24.9, 19.0)  # short a step later: one more step down
    assert out2[chw] == pytest.approx(out[chw] - chw_step)
    t0 += 900.0
    # back inside the margin, on the warm half of the band, the coil still short: held where it is
    out3, _ = step(t0 + 1800.0, 24.5, 19.0)
    assert out3[chw] == pytest.approx(out2[chw]) and out3[fan] == pytest.approx(out2[fan])
    # the coil reaches its setpoint again, the zone still above its band centre: still held
    out4, _ = step(t0 + 2700.0, 24.5, float(out3[0]) + 0.2)
    assert out4[chw] == pytest.approx(out3[chw])
    # back at the band centre: released, the policy's chilled water passes (within the rate limit)
    out4b, _ = step(t0 + 3600.0, 23.95, float(out4[0]) + 0.2)
    assert out4b[chw] > out4[chw]
    # the zone on the cool half of its band, the coil short: the policy's values pass too
    layer = SafetyLayer(Settings(database_url="sqlite://", models_dir=models))
    for k in range(12):
        step(900.0 * k, 24.0, 23.0)
    out5, _ = step(t0, 23.9, 20.0)
    assert out5[chw] == pytest.approx(18.0) and out5[fan] == pytest.approx(0.2)
    # on the warm half but never past the margin (a policy running the coil flat out on purpose, with the
    # chilled water as its lever): nothing to hold, its values pass
    out6, _ = step(t0 + 900.0, 24.6, 20.0)
    assert out6[chw] == pytest.approx(18.0) and out6[fan] == pytest.approx(0.2)


def test_a_cold_step_starts_from_the_setpoints_the_bms_reads_back():
    """A zone's first step (no recent setpoint of this layer): with the plant's active setpoints read back
    by the client, the rate limit counts from them and the envelope holds the zone off the cold edge; without
    them the layer assumes the safe side (full airflow) and the envelope cannot run. Measured on held-out
    z2-fans: from full airflow the first step went 0.65 -> 0.82 with 2.5 C colder air and the light,
    lagged zone fell 1.3 C below the band; read back, the first step ran 0.58 and the zone stayed in band."""
    from pathlib import Path

    from policy_artefact.artefact import load_artefact
    from service.actions.safety import SafetyLayer, check_observation
    from service.settings import Settings

    models = Path(__file__).resolve().parents[3] / "models"
    art = load_artefact(models / "a")
    lows, highs = art.obs_low.tolist(), art.obs_high.tolist()
    base = {n: 0.5 * (lo + hi) for n, lo, hi in zip(art.obs_names, lows, highs, strict=True)}
    obs = dict(
        base, zone_air_temperature=23.4, supply_air_temperature=18.0
    )  # band 23..25: 0.2 C off the edge
    psi = {"temperature_setpoint": 24.0}
    cold_policy = np.array([14.0, 0.5])  # 4 C colder air at the airflow the plant runs
    i_sa, i_f = (
        art.action_names.index("supply_air_temperature_setpoint"),
        art.action_names.index("airflow_fraction"),
    )
    settings = Settings(database_url="sqlite://", models_dir=models)
    rate = settings.rate_limit_fraction * (art.act_high - art.act_low)

    def first_step(readback: dict[int, float] | None) -> tuple[np.ndarray, set[str]]:
        layer = SafetyLayer(settings)
        d = layer.step("z", art, check_observation(art, obs), psi, True, 0.0, 0.0, cold_policy.copy, readback)
        assert d.controller == "policy", d.reasons
        return d.setpoints, {o["kind"] for o in d.overrides}

    guessed, kinds = first_step(None)
    assert guessed[i_f] == pytest.approx(art.act_high[i_f] - rate[i_f])  # from the safe side, full airflow
    assert guessed[i_sa] == pytest.approx(14.0) and "envelope" not in kinds
    read, kinds = first_step({i_sa: 18.0, i_f: 0.5})
    assert read[i_f] == pytest.approx(0.5)  # the plant's own airflow, not a step towards full
    assert "envelope" in kinds and read[i_sa] > 17.5, read  # 4 C colder air would take the zone off the band
    partial, kinds = first_step({i_f: 0.5})  # a read-back of some actions only: no envelope reference
    assert partial[i_f] == pytest.approx(0.5) and "envelope" not in kinds


def test_envelope_adds_air_when_a_zone_past_its_hot_margin_has_no_supply_air_left():
    """Past the hot margin with the supply setpoint within SUPPLY_HEADROOM_C of its floor, a policy at
    minimum airflow gets one rate-limit step more air, even where the colder supply setpoint alone is
    predicted to hold the zone (a load step or a lagged reading would find nothing left); inside the
    margin the airflow is only held."""
    from pathlib import Path

    from policy_artefact.artefact import load_artefact
    from service.actions.safety import SUPPLY_HEADROOM_C, SafetyLayer, check_observation
    from service.settings import Settings

    models = Path(__file__).resolve().parents[3] / "models"
    art = load_artefact(models / "a")
    settings = Settings(database_url="sqlite://", models_dir=models)
    i_sa, i_f = (
        art.action_names.index("supply_air_temperature_setpoint"),
        art.action_names.index("airflow_fraction"),
    )
    floor, f_min = float(art.act_low[i_sa]), float(art.act_low[i_f])
    rate = settings.rate_limit_fraction * float(art.act_high[i_f] - art.act_low[i_f])
    lows, highs = art.obs_low.tolist(), art.obs_high.tolist()
    base = {n: 0.5 * (lo + hi) for n, lo, hi in zip(art.obs_names, lows, highs, strict=True)}
    psi = {"temperature_setpoint": 24.0}  # band 23..25, hot margin edge 24.8 C
    supply = floor + 0.5 * SUPPLY_HEADROOM_C
    held = np.array([supply, f_min])

    def second_step(zone: float) -> np.ndarray:
        layer = SafetyLayer(settings)
        calm = dict(base, zone_air_temperature=24.5, supply_air_temperature=supply)
        plant_runs = {i_sa: supply, i_f: f_min}  # the BMS's read-back: the plant runs the policy's setpoints
        first = layer.step("z", art, check_observation(art, calm), psi, True, 0.0, 0.0, held.copy, plant_runs)
        assert first.controller == "policy" and first.setpoints[i_f] == pytest.approx(f_min)
        obs = dict(base, zone_air_temperature=zone, supply_air_temperature=supply)
        d = layer.step("z", art, check_observation(art, obs), psi, True, 900.0, 900.0, held.copy)
        assert d.controller == "policy", d.reasons
        return d.setpoints

    past = second_step(24.9)  # 0.1 C past the margin, inside the hand-off margin
    assert past[i_f] == pytest.approx(f_min + rate), past
    inside = second_step(24.6)
    assert inside[i_f] == pytest.approx(f_min), inside


def test_a_short_coil_past_its_hot_margin_gets_its_water_stepped_not_more_air():
    """The extra air past the hot margin is for a coil that reaches its setpoint: a short coil's supply
    setpoint at the floor is not what it delivers, and its water setpoint steps instead (both levers at
    once, from one noisy reading, took family d's zone on z1-sensors 1.4 C down in a step); nor for a coil
    whose water is held on its safe side from a step before."""
    from pathlib import Path

    from policy_artefact.artefact import load_artefact
    from service.actions.safety import SafetyLayer, check_observation
    from service.settings import Settings

    models = Path(__file__).resolve().parents[3] / "models"
    art = load_artefact(models / "d")
    settings = Settings(database_url="sqlite://", models_dir=models)
    names = art.action_names
    i_sa, i_f = names.index("supply_air_temperature_setpoint"), names.index("airflow_fraction")
    i_cw = names.index("chilled_water_setpoint")
    floor = float(art.act_low[i_sa])
    lows, highs = art.obs_low.tolist(), art.obs_high.tolist()
    base = {n: 0.5 * (lo + hi) for n, lo, hi in zip(art.obs_names, lows, highs, strict=True)}
    psi = {"temperature_setpoint": 24.0}  # band 23..25, hot margin edge 24.8 C
    held = 0.5 * (art.act_low + art.act_high)
    held[i_sa], held[i_f], held[i_cw] = floor + 0.5, 0.66, 16.0  # within the 1 C headroom of the floor
    short = dict(base, supply_air_temperature=floor + 6.0)  # the coil delivers 6 C above its setpoint
    layer = SafetyLayer(settings)
    plant_runs = {j: float(v) for j, v in enumerate(held)}
    first = layer.step("z", art, check_observation(art, dict(short, zone_air_temperature=24.5)), psi, True, 0.0,
                       0.0, held.copy, plant_runs)  # fmt: skip
    assert first.controller == "policy"
    d = layer.step("z", art, check_observation(art, dict(short, zone_air_temperature=24.9)), psi, True, 900.0,
                   900.0, held.copy)  # fmt: skip
    assert d.controller == "policy", d.reasons
    assert d.setpoints[i_f] == pytest.approx(0.66)  # no extra air
    assert d.setpoints[i_cw] < 16.0 - 0.5  # the water stepped towards its safe side
    # the colder water reached the coil (supply air at its setpoint again) and the zone still reads past the
    # margin: the water is held on its safe side, and no extra air comes on top of it (the two levers at
    # once took d's 27 C zone on z1-sensors from 27.56 to 25.16 C in two steps on a noisy 27.94 C reading)
    reached = dict(base, supply_air_temperature=float(d.setpoints[i_sa]), zone_air_temperature=24.9)
    third = layer.step("z", art, check_observation(art, reached), psi, True, 1800.0, 1800.0, held.copy)
    assert third.controller == "policy", third.reasons
    assert third.setpoints[i_f] == pytest.approx(0.66)  # still no extra air
    assert third.setpoints[i_cw] <= d.setpoints[i_cw] + 1e-9  # the water stays on its safe side
