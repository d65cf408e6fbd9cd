"""The closed-loop demo over real HTTP: events reach the service, telemetry alone reveals a server
installation, the retraining baseline keeps its old policy, faults trigger the fallback, a restart is
ridden out, and the report folder holds what it promises."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from plant.bms.demo import run_demo

pytestmark = pytest.mark.slow


def test_smoke_demo_dcopilot_vs_retrain(tmp_path: Path, demo_models: Path) -> None:
    report = tmp_path / "report"
    results, phases = run_demo("smoke", report, demo_models, retrain_window_days=3.0)
    dco, retrain = results
    assert [r.mode for r in results] == ["dcopilot", "retrain"]
    assert len(dco.rows) == len(retrain.rows) == 192
    sla, servers = dco.events
    assert sla.event.type == "sla_change" and sla.sim_latency_h == 0.0  # the next step already uses it
    # mu changed only in the plant: the service noticed from telemetry within a few hours
    assert servers.event.type == "server_installation"
    assert servers.sim_latency_h is not None and 0.0 < servers.sim_latency_h <= 3.0
    # the baseline's window (3 days) outlasts the run: its policy never changes after commissioning
    assert all(rec.new_policy is None for rec in retrain.events)
    assert len({r["active_policy_id"] for r in retrain.rows}) == 1
    assert len({r["active_policy_id"] for r in dco.rows}) >= 3
    # the plant is judged against the SLA in force: the band moves with the SLA change at step 48
    assert {r["band_high"] for r in dco.rows[:48]} == {26.0} and {r["band_high"] for r in dco.rows[48:]} == {
        24.0
    }
    assert {r["server_units"] for r in dco.rows[96:]} == {145.0}
    # phases: start, after the SLA change, after the installation, for each mode
    assert [(p["mode"], p["days"]) for p in phases] == [
        ("dcopilot", "0-0.5"), ("dcopilot", "0.5-1"), ("dcopilot", "1-2"),
        ("retrain", "0-0.5"), ("retrain", "0.5-1"), ("retrain", "1-2"),
    ]  # fmt: skip
    # before any event both runs are the same plant, seed and policy
    assert phases[0]["violation_C"] == pytest.approx(phases[3]["violation_C"], abs=1e-9)
    for name in ("steps.csv", "phases.csv", "events.csv", "index.html", "zone_hall1-zone1.png"):
        assert (report / name).stat().st_size > 0, name
    with (report / "steps.csv").open() as fh:
        assert sum(1 for _ in csv.DictReader(fh)) == 384
    assert "zone_hall1-zone1.png" in (report / "index.html").read_text()


def test_faults_fall_back_and_restart_is_ridden_out(tmp_path: Path, demo_models: Path) -> None:
    results, _ = run_demo("faults", tmp_path / "report", demo_models, baseline=False)
    (res,) = results
    rows = res.rows
    assert len(rows) == 288  # no step lost to the restart
    assert res.retries > 0 and res.outage_s > 0  # the restart was a real outage
    missing = [r for r in rows if 48 <= r["step"] < 56]
    assert all(r["fallback"] and "missing" in r["safety_reason"] for r in missing)
    implausible = [r for r in rows if 96 <= r["step"] < 104]
    assert all(r["fallback"] and "out_of_range" in r["safety_reason"] for r in implausible)
    it_missing = [r for r in rows if 192 <= r["step"] < 196]
    assert all(r["fallback"] and "missing" in r["safety_reason"] for r in it_missing)
    stale = [r for r in rows if 240 <= r["step"] < 244]
    assert all(r["fallback"] and "stale" in r["safety_reason"] for r in stale)
    assert not any("stale" in r["safety_reason"] for r in rows if r["step"] < 240 or r["step"] >= 244)
    # the network outage (steps 264..267): the last answer held for its 30 minutes, then the local law
    assert [r["setpoint_source"] for r in rows[262:270]] == (
        [
            "service",
            "service",
            "held",
            "local_fallback",
            "local_fallback",
            "local_fallback",
            "service",
            "service",
        ]
    )
    assert (
        rows[264]["act_supply_air_temperature_setpoint"] == rows[263]["act_supply_air_temperature_setpoint"]
    )


def test_held_out_variants_scenario_runs_through_its_events(tmp_path: Path, demo_models: Path) -> None:
    """The shipped held-out scenario: six zones on plants never trained on, an SLA change on the
    independent plant whose telemetry estimate lies far outside the envelope (0.3 kW servers read as ~50
    servers of 1 kW): the psi-only post must be served with the envelope edge, not refused."""
    results, phases = run_demo("held-out-variants", tmp_path / "report", demo_models, baseline=False)
    (res,) = results
    assert len(res.rows) == 6 * 7 * 96  # every zone, every step
    sla = [rec for rec in res.events if rec.event.type == "sla_change"]
    assert len(sla) == 2 and all(rec.new_policy is not None and rec.sim_latency_h == 0.0 for rec in sla)
    indep = [r for r in res.rows if r["zone"] == "v-independent" and r["day"] >= 3.5]
    assert {r["band_high"] for r in indep} == {27.0}  # judged against the new 26 C SLA
    assert {p["zone"] for p in phases} == {"v-independent", "v-combined", "v-weak-coil", "v-fans",
                                           "v-light-steps", "v-light-steps-sup"}  # fmt: skip


def test_a_metered_crac_fan_reaches_the_service(tmp_path: Path, demo_models: Path) -> None:
    """A zone whose scenario names `meters: [crac_fan_power]` posts the plant's fan power with its telemetry
    (the service stores it per bucket for the heat balance); the unmetered zone beside it posts none."""
    import sqlite3

    from plant.bms.scenario import parse_scenario

    zone = {"family": "a", "mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24.0}}
    sc = parse_scenario(
        {"name": "metered", "days": 0.5, "zones": [{"id": "plain", **zone}, {"id": "metered", **zone, "meters": ["crac_fan_power"]}]},
        "metered.yaml",
    )  # fmt: skip
    results, _ = run_demo(sc, tmp_path / "report", demo_models, baseline=False)
    with sqlite3.connect(tmp_path / "report" / "dcopilot.db") as db:
        got = dict(db.execute(
            "select zone_id, sum(coil_fan_power_n) || ' ' || sum(coil_fan_power_sum) || ' ' || sum(coil_n) "
            "from telemetry_aggregates group by zone_id"
        ).fetchall())  # fmt: skip
    n_plain, _, coil_plain = (float(x) for x in got["plain"].split())
    n_fan, fan_sum, coil = (float(x) for x in got["metered"].split())
    assert n_plain == 0 and coil_plain > 0
    assert n_fan == coil > 40  # every heat-balance sample of the metered zone carried the fan's power
    # the scene's CRAC fan: 15 kW at full speed, ~f^3 of it at the airflows a policy serves (f 0.3-1.0)
    assert 0.3 < fan_sum / n_fan < 15.0
    rows = [r for r in results[0].rows if r["zone"] == "metered"]
    assert len(rows) == 48
