"""The whole identified mu online (service.telemetry.plant_context_estimate): known parameters recovered from synthetic
telemetry and served airflow, refusals without excitation, a metered CRAC fan, the view through the API, and migrations 0008-0009.

The synthetic room (mu_synth) is the plant's two-node heat balance with known parameters, sampled every 15
minutes as the BMS emulator posts; the buckets are built as the service stores them.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from mu_synth import Room, RoomSim, load, outdoor, simulate
from svc_testlib import make_zone

from service.telemetry.plant_context_estimate import (
    CAPACITY_CAVEAT,
    CoilBucket,
    _judge,
    estimate_plant_context,
)
from service.telemetry.power_line import Bucket

BUCKET = 300.0
DAY = 86400.0
# tolerances the estimator meets on these rooms (2 days, 15-minute samples, PRBS on airflow and supply air)
TOL = {"it_design_load": 0.01, "airflow_per_it_kw": 0.10, "thermal_capacity": 0.15}  # relative
TOL_ABS = {"inlet_sensitivity": 0.5, "idle_fraction": 0.03}  # %/K, fraction

ROOMS = {
    "nominal": Room(),  # zone 1: 120 kW, 25 kg/s, 60 MJ/K, no leakage, 50 % idle
    # z1-independent-like: no idle floor, +6.7 %/K above 20 C, 15.6 kg/s
    "leaky": Room(
        idle_kw=0.0, dynamic_kw=40.0, sensitivity=0.067, knee=20.0, m_design=15.6, fan_kw=9.4, supply_c=20.0
    ),
    "heavy": Room(c_mass=120000.0, m_design=22.5),  # z1-heavy-like: 2x mass, 0.9x airflow
}


def buckets(d: dict[str, np.ndarray]) -> tuple[list[Bucket], list[CoilBucket]]:
    b, c = [], []
    for i in range(len(d["t"])):
        t = float(d["t"][i])
        start = math.floor(t / BUCKET) * BUCKET
        tz, p, f = float(d["zone"][i]), float(d["it_power"][i]), float(d["airflow"][i])
        b.append(Bucket(start, 1, p, float(d["util"][i]), 0.0, tz))
        c.append(
            CoilBucket(start, 1, t - start, p, f * (tz - d["supply"][i]), f**3, d["outdoor"][i] - tz, tz)
        )
    return b, c


@pytest.mark.parametrize("name", sorted(ROOMS))
def test_known_parameters_are_recovered(name):
    room = ROOMS[name]
    d = simulate(room, days=2.0, seed=1)
    b, c = buckets(d)
    v = estimate_plant_context(b, c, float(d["t"][-1]) + 1.0, DAY)
    truth, got = room.truth(), v.by_name()
    assert v.n_buckets == 96 and v.n_intervals == 96 - 8  # a day of intervals, less the storage FIR's lags
    for k, t in truth.items():
        p = got[k]
        # the capacity is always `uncertain` (CAPACITY_CAVEAT: biased beyond its error on the real plant)
        assert p.status == ("uncertain" if k == "thermal_capacity" else "ok"), (k, p)
        assert p.estimate is not None and p.stderr is not None and p.stderr > 0
        if k in TOL:
            assert abs(p.estimate - t) <= TOL[k] * t, (k, p.estimate, t)
        else:
            assert abs(p.estimate - t) <= TOL_ABS[k], (k, p.estimate, t)


def test_no_excitation_is_refused_with_reasons():
    """A flat load, fixed airflow and supply air: no number for what the data cannot separate."""
    d = simulate(ROOMS["nominal"], days=1.2, seed=1, excite=False)
    b, c = buckets(d)
    got = estimate_plant_context(b, c, float(d["t"][-1]) + 1.0, DAY).by_name()
    assert {p.status for p in got.values()} == {"not_identifiable"}
    assert all(p.estimate is None and p.stderr is None for p in got.values())
    assert "utilisation spread 0.000 < 0.03" in got["it_design_load"].reason
    assert got["airflow_per_it_kw"].reason == got["thermal_capacity"].reason
    assert got["airflow_per_it_kw"].reason.endswith("are collinear")


def test_fixed_airflow_and_supply_air_still_read_the_airflow_scale():
    """Load varies (IT terms fitted) but the served airflow and the supply air never move (a policy riding
    the band): the coil heat swings only 4.3 kW (std). With the fan heat tied to the airflow the level of
    the heat balance gives the airflow scale; fitted free, the fan term took the level and the scale was
    +9 % off and sure of itself. The storage is seen through the load-driven zone swings."""
    room, rng = Room(dynamic_kw=20.0, idle_kw=100.0), np.random.default_rng(3)
    sim, rows = RoomSim(room), []
    for i in range(120):
        rows.append(sim.step(0.6, 17.0, load(i / 4.0, rng), outdoor(i / 4.0)))
    d = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    b, c = buckets(d)
    got = estimate_plant_context(b, c, float(d["t"][-1]) + 1.0, DAY).by_name()
    assert got["it_design_load"].status == "ok" and abs(got["it_design_load"].estimate - 120.0) < 0.5
    assert got["idle_fraction"].status == "ok" and abs(got["idle_fraction"].estimate - 100.0 / 120.0) < 0.01
    p = got["airflow_per_it_kw"]
    assert p.status == "ok" and abs(p.estimate / (25.0 / 120.0) - 1.0) < 0.02
    cap = got["thermal_capacity"]
    assert (
        cap.status == "uncertain" and cap.reason == CAPACITY_CAVEAT and abs(cap.estimate - 60.0) < 0.15 * 60
    )


@pytest.mark.parametrize("fan_kw", [7.5, 25.0])  # 0.3 and 1.0 kW per kg/s against the assumed 0.6
def test_a_fan_unlike_the_assumed_one_biases_the_airflow_scale_within_its_error(fan_kw):
    """The specific fan heat is assumed (SPECIFIC_FAN_HEAT), not fitted: a CRAC fan half or 1.7x as heavy
    moves the airflow scale by a few %, in the direction of the unmodelled heat, and the reported error
    (which carries the assumption's spread) covers it."""
    d = simulate(Room(fan_kw=fan_kw), days=2.0, seed=1)
    b, c = buckets(d)
    p = estimate_plant_context(b, c, float(d["t"][-1]) + 1.0, DAY).by_name()["airflow_per_it_kw"]
    truth = 25.0 / 120.0
    assert p.status == "ok" and p.estimate is not None and p.stderr is not None
    assert 0.01 < abs(p.estimate / truth - 1.0) < 0.06
    assert (p.estimate > truth) == (fan_kw < 15.0)  # a lighter fan than assumed: less heat, more airflow read
    assert abs(p.estimate - truth) < 2.5 * p.stderr
    # the site's own fan data (DCOPILOT_CRAC_SPECIFIC_FAN_HEAT): the bias goes, the error narrows
    known = estimate_plant_context(b, c, float(d["t"][-1]) + 1.0, DAY, fan_heat=(fan_kw / 25.0, 0.02))
    q = known.by_name()["airflow_per_it_kw"]
    assert q.estimate is not None and q.stderr is not None
    assert abs(q.estimate / truth - 1.0) < 0.01 and q.stderr < 0.5 * p.stderr
    assert known.nuisance["crac_fan_kw"] == pytest.approx(fan_kw, rel=0.01)


def test_a_metered_fan_replaces_the_assumed_fan_heat():
    """Where the samples carry the CRAC fan's power (`crac_fan_power`), its measured heat enters the balance
    instead of the assumed specific fan heat: a fan 1.7x the assumed one is then read right."""
    room = Room(fan_kw=25.0)  # 1.0 kW per kg/s against the assumed 0.6
    d = simulate(room, days=2.0, seed=1)
    b, c = buckets(d)
    truth = 25.0 / 120.0
    assumed = estimate_plant_context(b, c, float(d["t"][-1]) + 1.0, DAY)
    p_fan = 25.0 * d["airflow"] ** 3  # what a meter on the fan drive reads (affinity law)
    metered = [replace(x, fan_power_sum=float(w), fan_power_n=1) for x, w in zip(c, p_fan, strict=True)]
    got = estimate_plant_context(b, metered, float(d["t"][-1]) + 1.0, DAY)
    a0, a1 = assumed.by_name()["airflow_per_it_kw"], got.by_name()["airflow_per_it_kw"]
    assert a0.estimate is not None and a1.estimate is not None and a1.stderr is not None
    assert abs(a0.estimate / truth - 1.0) > 0.03  # assumed: biased by the heavier fan
    assert abs(a1.estimate / truth - 1.0) < 0.01 and a1.status == "ok"
    assert got.nuisance["crac_fan_metered_share"] == 1.0 and assumed.nuisance["crac_fan_metered_share"] == 0.0
    # one bucket without the reading: its intervals fall back to the assumed heat, the rest stay metered
    k = len(metered) - 30  # inside the window (the last day)
    gap = [*metered[:k], replace(metered[k], fan_power_n=0, fan_power_sum=0.0), *metered[k + 1 :]]
    mixed = estimate_plant_context(b, gap, float(d["t"][-1]) + 1.0, DAY)
    assert 0.9 < mixed.nuisance["crac_fan_metered_share"] < 1.0


def test_few_samples_and_missing_readings_are_not_identifiable():
    d = simulate(ROOMS["nominal"], days=2.0, seed=1)
    b, c = buckets(d)
    t_end = float(d["t"][5]) + 1.0
    got = estimate_plant_context(b[:6], c[:6], t_end, DAY).by_name()
    assert got["it_design_load"].status == "not_identifiable"
    assert got["it_design_load"].reason == "6 buckets (need 8)"
    assert got["thermal_capacity"].reason.startswith("0 heat-balance intervals")
    # a day of IT power without the coil readings: the IT terms only
    got = estimate_plant_context(b, [], float(d["t"][-1]) + 1.0, DAY).by_name()
    assert got["idle_fraction"].status == "ok" and got["airflow_per_it_kw"].status == "not_identifiable"


def test_outside_the_envelope_is_flagged_with_the_number():
    d = simulate(ROOMS["nominal"], days=1.5, seed=2)
    b, c = buckets(d)
    v = estimate_plant_context(b, c, float(d["t"][-1]) + 1.0, DAY, design_envelope=(50.0, 100.0))
    p = v.by_name()["it_design_load"]
    assert (
        p.status == "outside_envelope" and abs(p.estimate - 120.0) < 1.0 and (p.low, p.high) == (50.0, 100.0)
    )
    assert "outside [50, 100]: flagged; the policy reads the range's edge" in p.reason


def test_a_still_zone_away_from_25_c_makes_the_it_terms_uncertain():
    """A zone held at 24 C (no temperature spread): the design load is the power at 24 C; a plant with
    leakage above 24 C (z2-fans) draws more at 25 C, so the number is shown as uncertain with why."""
    rng = np.random.default_rng(1)
    b = [
        Bucket(900.0 * i, 1, 120.0 * (0.5 + 0.5 * u), u, 0.0, 24.0)
        for i, u in enumerate(rng.uniform(0.4, 0.9, 40))
    ]
    got = estimate_plant_context(b, [], 900.0 * 40, DAY).by_name()
    p = got["it_design_load"]
    assert abs(p.estimate - 120.0) < 1e-6 and p.status == "uncertain"
    assert p.reason == "stated at the window's 24.0 C, not at 25 C: no temperature spread to restate it"
    assert got["inlet_sensitivity"].status == "not_identifiable"
    b = [Bucket(x.start, 1, x.it_power_sum, x.utilisation_sum, 0.0, 25.2) for x in b]  # near 25 C: fine
    assert estimate_plant_context(b, [], 900.0 * 40, DAY).by_name()["it_design_load"].status == "ok"


def test_status_rules():
    # consistent with the range within two standard errors: not flagged
    assert _judge("idle_fraction", -0.005, 0.03, (0.0, 0.95)).status == "ok"  # tolerance 0.05
    assert _judge("idle_fraction", -0.01, 0.003, (0.0, 0.95)).status == "outside_envelope"
    # a capacity the data cannot bound above zero is no number (a lagging sensor gave -39 +- 27 MJ/K)
    p = _judge("thermal_capacity", -39.3, 27.0, (5.0, 2000.0))
    assert p.status == "not_identifiable" and p.estimate is None
    assert p.reason == "-39.3 +- 27 MJ/K: not bounded above zero"
    assert _judge("thermal_capacity", 60.0, 6.0, (5.0, 2000.0)).status == "ok"  # 10 % error, tolerance 20 %
    assert _judge("thermal_capacity", 60.0, 20.0, (5.0, 2000.0)).status == "uncertain"
    assert _judge("thermal_capacity", 60.0, 61.0, (5.0, 2000.0)).status == "not_identifiable"  # > 5 x 20 %
    assert _judge("it_design_load", 165.2, 0.5, (100.0, 150.0)).status == "outside_envelope"


def test_zone_view_shows_the_vector_from_served_airflow(start_service, sqlite_url, models_dir):
    """Closed loop through the API: the room runs the setpoints the service serves; telemetry pairs each
    sample with the airflow served for the step before it (the action history) and the zone view shows the
    same vector the estimator gives on those pairs, with the site's specific fan heat from the settings."""
    service = start_service(sqlite_url, models_dir, DCOPILOT_CRAC_SPECIFIC_FAN_HEAT="0.9")
    op, it = service.client("operator"), service.client("integrator")
    make_zone(op, "muv1")
    rng = np.random.default_rng(4)
    sim = RoomSim(ROOMS["nominal"], t0=1.767e9)
    flow = supply = None
    obs = {"zone_air_temperature": 24.0, "supply_air_temperature": 17.0, "it_power": 90.0}
    samples = []
    for i in range(40):
        hours = i / 4.0
        if flow is not None and supply is not None:
            s = sim.step(flow, supply, load(hours, rng), outdoor(hours))
            samples.append(s)
            obs = {
                "zone_air_temperature": s["zone"],
                "supply_air_temperature": s["supply"],
                "it_power": s["it_power"],
            }
            extra = {"zone_air_temperature": s["zone"], "supply_air_temperature": s["supply"],
                     "outdoor_dry_bulb": s["outdoor"],
                     "crac_fan_power": ROOMS["nominal"].fan_kw * s["airflow"] ** 3}  # fmt: skip
            sample = {
                "timestamp": s["t"],
                "it_power": s["it_power"],
                "workload_utilisation": s["util"],
                "extra": extra,
            }
            r = it.post("/v1/zones/muv1/telemetry", json={"samples": [sample]})
            assert r.status_code == 200, r.text
        full = {**obs, "workload_utilisation": 0.6, "workload_next": 0.6, "outdoor_dry_bulb": outdoor(hours),
                "outdoor_wet_bulb": 20.0}  # fmt: skip
        r = it.post("/v1/zones/muv1/actions", json={"timestamp": sim.t, "observation": full})
        assert r.status_code == 200, r.text
        flow = float(r.json()["setpoints"]["airflow_fraction"])
        supply = float(r.json()["setpoints"]["supply_air_temperature_setpoint"])

    r = op.get("/v1/zones/muv1")
    assert r.status_code == 200
    vec = r.json()["mu_vector"]
    assert vec is not None and vec["n_buckets"] == 39 and vec["inlet"].startswith("zone_air_temperature")
    assert vec["at"] == samples[-1]["t"]
    got = {p["name"]: p for p in vec["parameters"]}
    assert list(got) == ["it_design_load", "airflow_per_it_kw", "thermal_capacity", "inlet_sensitivity",
                         "idle_fraction"]  # fmt: skip
    assert got["it_design_load"]["envelope"] == [100.0, 150.0]  # trained 100-150 units x 1 kW peak
    assert abs(got["it_design_load"]["estimate"] - 120.0) < 3.0
    # 39 samples, 38 intervals less the storage FIR's 7 lags: every sample found its served airflow
    assert vec["n_intervals"] == 38 - 7
    d = {k: np.array([x[k] for x in samples]) for k in samples[0]}
    b, c = buckets(d)
    end = math.floor(d["t"][-1] / BUCKET) * BUCKET + BUCKET
    fan = ROOMS["nominal"].fan_kw * d["airflow"] ** 3  # the metered fan power the samples carried
    c = [replace(x, fan_power_sum=float(w), fan_power_n=1) for x, w in zip(c, fan, strict=True)]
    local = estimate_plant_context(b, c, end, DAY, (100.0, 150.0), fan_heat=(0.9, 0.2))
    assert vec["nuisance"]["crac_fan_metered_share"] == 1.0  # every interval's fan heat from the meter
    assert vec["nuisance"]["crac_fan_kw"] == pytest.approx(0.9 * vec["nuisance"]["m_design_kg_s"], rel=1e-9)
    for p in local.parameters:
        assert got[p.name]["status"] == p.status, (p, got[p.name])
        if p.estimate is not None:
            assert got[p.name]["estimate"] == pytest.approx(p.estimate, rel=1e-9)
            assert got[p.name]["stderr"] == pytest.approx(p.stderr, rel=1e-6)


def test_a_fan_power_reading_out_of_range_is_refused_by_name(shared_service):
    it, op = shared_service.client("integrator"), shared_service.client("operator")
    make_zone(op, "muv-fan")
    sample = {"timestamp": 1.767e9, "it_power": 90.0, "workload_utilisation": 0.5,
              "extra": {"zone_air_temperature": 24.0, "crac_fan_power": -3.0}}  # fmt: skip
    r = it.post("/v1/zones/muv-fan/telemetry", json={"samples": [sample]})
    assert r.status_code == 422 and "samples.0.extra.crac_fan_power=-3" in r.text, r.text
    sample["extra"]["crac_fan_power"] = 6.5  # kW
    assert it.post("/v1/zones/muv-fan/telemetry", json={"samples": [sample]}).status_code == 200
    # in W, declared: converted to kW like every other reading
    sample.update(timestamp=1.767e9 + 900.0, extra={"crac_fan_power": 6500.0})
    r = it.post("/v1/zones/muv-fan/telemetry", json={"samples": [sample], "units": {"crac_fan_power": "W"}})
    assert r.status_code == 200, r.text


def test_migrations_0008_0009_keep_existing_buckets(tmp_path):
    _migration_keeps_rows(f"sqlite:///{tmp_path / 'old.db'}")


def test_migrations_0008_0009_keep_existing_buckets_on_postgresql():
    from svc_testlib import postgres_url

    _migration_keeps_rows(postgres_url())


def _migration_keeps_rows(url: str) -> None:
    from sqlalchemy import create_engine, text

    from service.db.migrate import current, upgrade

    engine = create_engine(url)
    try:
        upgrade(engine, "0007")
        with engine.begin() as conn:
            conn.execute(text(
                "INSERT INTO zones (id, family, title, auto_mu, created_at, created_by, updated_at, version, "
                "revision_seq, mu_estimate, time_zone) VALUES ('z1', 'a', '', true, '2026-12-16 00:00:00', "
                "'t', '2026-12-16 00:00:00', 3, 1, 121.5, 'UTC')"
            ))  # fmt: skip
            conn.execute(text(
                "INSERT INTO telemetry_aggregates (zone_id, bucket_start, n, it_power_sum, it_power_min, "
                "it_power_max, utilisation_sum, per_unit_power_sum, extra_sums, updated_at) VALUES "
                "('z1', 1767000000, 3, 270.0, 88.0, 92.0, 1.5, 2.25, '{\"zone_air_temperature\": 72.3}', 5.0)"
            ))  # fmt: skip
        upgrade(engine)
        # head (0010: one step record per zone and time; 0011: policy probation; 0012: integration mode)
        assert current(engine) == "0012"
        with engine.connect() as conn:
            row = conn.execute(text(
                "SELECT n, it_power_sum, it_power_min, it_power_max, utilisation_sum, per_unit_power_sum, "
                "extra_sums, coil_n, coil_heat_sum, coil_zone_temperature_sum, coil_fan_power_n, "
                "coil_fan_power_sum FROM telemetry_aggregates"
            )).one()  # fmt: skip
            zone = conn.execute(text("SELECT mu_estimate, version, mu_vector FROM zones")).one()
        extra = row[6] if isinstance(row[6], dict) else __import__("json").loads(row[6])
        assert tuple(row[:6]) == (3, 270.0, 88.0, 92.0, 1.5, 2.25) and extra == {"zone_air_temperature": 72.3}
        assert tuple(row[7:]) == (0, 0.0, 0.0, 0, 0.0)
        assert tuple(zone) == (121.5, 3, None)
    finally:
        engine.dispose()


def test_a_window_colder_than_the_knee_leaves_the_inlet_sensitivity_uncertain():
    """Servers whose fans ramp 7.2 %/K above a 24 C inlet (6.7 %/K of the design load at 25 C): a room held
    at 19-22.6 C reads a flat power line, and the 0 %/K it fits is no statement about 25 C, so it is
    `uncertain` (the plant context then blends it with the nominal) and the reason names the warmest
    zone air; the same servers in a room that reaches 28 C are read `ok` within 1 %/K."""
    servers = {"sensitivity": 0.072, "knee": 24.0}
    cold, warm = Room(supply_c=15.0, **servers), Room(supply_c=19.0, **servers)
    truth = cold.truth()["inlet_sensitivity"]
    got = {}
    for name, room in (("cold", cold), ("warm", warm)):
        d = simulate(room, days=2.0, seed=1)
        b, c = buckets(d)
        got[name] = estimate_plant_context(b, c, float(d["t"][-1]) + 1.0, DAY).by_name()["inlet_sensitivity"]
    p = got["cold"]
    assert p.status == "uncertain" and p.estimate is not None and abs(p.estimate) < 0.5
    assert p.reason.startswith("the window's warmest zone air was 22.6 C") and "25 C" in p.reason
    q = got["warm"]
    assert q.status == "ok" and q.estimate is not None and abs(q.estimate - truth) < 1.0, q


def test_a_sample_carrying_the_fans_airflow_needs_no_served_setpoint(start_service, sqlite_url, models_dir):
    """A supervisory zone's site loop sets the fan: nothing the service served says what ran. Samples that
    carry it (extra.previous_airflow_fraction, the BMS's read-back over the interval) are paired with it;
    the same samples without it find no airflow at all."""
    service = start_service(sqlite_url, models_dir)
    op, it = service.client("operator"), service.client("integrator")
    rng = np.random.default_rng(7)
    sim = RoomSim(ROOMS["nominal"], t0=1.767e9)
    samples = []
    for i in range(40):
        hours = i / 4.0
        flow, supply = float(rng.uniform(0.4, 1.0)), float(rng.uniform(15.0, 19.0))  # the site loop's choice
        samples.append(sim.step(flow, supply, load(hours, rng), outdoor(hours)))
    for zone, carried in (("muv-read", True), ("muv-none", False)):
        make_zone(op, zone)
        for s in samples:
            extra = {"zone_air_temperature": s["zone"], "supply_air_temperature": s["supply"],
                     "outdoor_dry_bulb": s["outdoor"]}  # fmt: skip
            if carried:
                extra["previous_airflow_fraction"] = s["airflow"]
            sample = {"timestamp": s["t"], "it_power": s["it_power"], "workload_utilisation": s["util"],
                      "extra": extra}  # fmt: skip
            r = it.post(f"/v1/zones/{zone}/telemetry", json={"samples": [sample]})
            assert r.status_code == 200, r.text
    read = op.get("/v1/zones/muv-read").json()["mu_vector"]
    none = op.get("/v1/zones/muv-none").json()["mu_vector"]
    assert read is not None and read["n_intervals"] == 39 - 7  # every interval paired with its airflow
    assert none is None or none["n_intervals"] == 0
    got = {p["name"]: p for p in read["parameters"]}
    assert abs(got["it_design_load"]["estimate"] - 120.0) < 3.0
