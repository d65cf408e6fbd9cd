"""Plant-context observations in the service (policy_artefact.plant_context): the zone's policy reads the
airflow per kW of IT from the zone's own ``ok`` online estimate (the trained range's edge for one beyond
it), else the artefact's nominal plant at the zone's IT design load; a client's value wins; the value is clipped into the trained range; the served
setpoints change with it."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from svc_testlib import family_dict, obs_a

from policy_artefact import load_artefact
from service.policies.plant_context import resolve

T0 = 1_800_000_000.0
CTX = "plant_airflow_per_it_kw"
LOW, HIGH = 0.1, 0.3
NOMINAL_AIRFLOW, PEAK = 25.0, 1.5  # kg/s of the nominal plant, kW per server unit (the fixture's estimator)


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from artefact_fixtures import make_test_artefact

    root = tmp_path_factory.mktemp("ctx-models")
    make_test_artefact(
        root / "a",
        family_dict("a"),
        seed=3,
        hidden=(32, 32),
        hyper_hidden=(64, 64),
        head_scale=0.5,
        previous_actions=True,
        plant_context={"airflow_per_it_kw": (LOW, HIGH)},
        nominal_design_airflow=NOMINAL_AIRFLOW,
    )
    return root


@pytest.fixture(scope="module")
def client(models: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    from service.app import create_app
    from service.settings import Settings

    db = tmp_path_factory.mktemp("ctx-db") / "registry.db"
    settings = Settings(
        database_url=f"sqlite:///{db}", models_dir=models, auth_disabled=True, staleness_clock="zone"
    )
    with TestClient(create_app(settings)) as c:
        yield c


def vector(status: str, estimate: float | None, design: tuple[str, float] | None = None) -> dict[str, Any]:
    """A stored mu vector (service.telemetry.plant_context_estimate, `as_dict`) with the airflow entry."""
    params = [{"name": "airflow_per_it_kw", "unit": "kg/s/kW", "estimate": estimate, "stderr": 0.01,
               "status": status, "envelope": [LOW, HIGH], "reason": ""}]  # fmt: skip
    if design is not None:
        params.append({"name": "it_design_load", "unit": "kW", "estimate": design[1], "stderr": 1.0,
                       "status": design[0], "envelope": [150.0, 225.0], "reason": ""})  # fmt: skip
    return {"t": T0, "parameters": params}


def test_resolve_prefers_an_ok_estimate_else_the_nominal_plant(models: Path) -> None:
    art = load_artefact(models / "a")
    mu = {"server_units": 120.0}
    nominal = NOMINAL_AIRFLOW / (120.0 * PEAK)  # 0.1389 kg/s/kW
    assert resolve(art, None, mu)[CTX].value == pytest.approx(nominal)
    assert resolve(art, None, mu)[CTX].source == "nominal"
    got = resolve(art, vector("ok", 0.2), mu)[CTX]
    assert (got.value, got.source) == (pytest.approx(0.2), "estimate")
    assert resolve(art, vector("not_identifiable", 0.2), mu)[CTX].source == "nominal"
    # a confident estimate beyond the trained range: the range's edge (the nearest trained plant), not the
    # nominal mid-range value; the raw estimate kept
    for raw, edge in ((0.45, HIGH), (0.05, LOW)):
        got = resolve(art, vector("outside_envelope", raw), mu)[CTX]
        assert (got.source, got.value, got.raw) == ("edge", pytest.approx(edge), pytest.approx(raw))
    # an uncertain estimate is blended by precision: its error (at least 10 %) against the nominal's 30 %
    got = resolve(art, vector("uncertain", 0.2), mu)[CTX]
    w_e, w_n = 1 / (0.1 * 0.2) ** 2, 1 / (0.3 * nominal) ** 2
    assert got.source == "blend" and got.value == pytest.approx((w_e * 0.2 + w_n * nominal) / (w_e + w_n))
    assert nominal < got.value < 0.2 and got.value > 0.9 * 0.2
    # an ok design-load estimate restates the nominal airflow at the measured IT load, and so does a
    # confident one beyond the trained server range (a 240 kW plant has the nominal air of 240 kW)
    got = resolve(art, vector("not_identifiable", None, ("ok", 125.0)), mu)[CTX]
    assert got.value == pytest.approx(NOMINAL_AIRFLOW / 125.0)
    got = resolve(art, vector("not_identifiable", None, ("outside_envelope", 240.0)), mu)[CTX]
    assert (got.source, got.value) == ("nominal", pytest.approx(NOMINAL_AIRFLOW / 240.0))
    got = resolve(art, vector("not_identifiable", None, ("uncertain", 240.0)), mu)[CTX]
    assert got.value == pytest.approx(nominal)  # a doubtful load: the active spec's server count
    # outside the trained range: clipped, the raw value kept
    high = resolve(art, vector("ok", 0.45), mu)[CTX]
    assert (high.value, high.raw) == (pytest.approx(HIGH), pytest.approx(0.45))
    assert resolve(art, None, {"server_units": 2000.0})[CTX].value == pytest.approx(LOW)


def put_zone(c: TestClient, zone_id: str, units: float = 120.0) -> None:
    spec = {"mu": {"server_units": units}, "psi": {"temperature_setpoint": 24.0}, "reason": "test"}
    c.put(f"/v1/zones/{zone_id}", json={"family": "a", "spec": spec}).raise_for_status()


_STEPS = itertools.count()


def act(c: TestClient, zone_id: str, t: float | None = None, **extra: float) -> dict[str, Any]:
    """One step; each call a new step (a repeated timestamp would be a retry, answered from memory)."""
    t = T0 + next(_STEPS) if t is None else t
    body = {"timestamp": t, "observation": obs_a(**extra), "on_invalid": "fallback"}
    r = c.post(f"/v1/zones/{zone_id}/actions", json=body)
    assert r.status_code == 200, r.text
    return r.json()


def test_served_step_reads_the_nominal_then_the_estimate(client: TestClient) -> None:
    put_zone(client, "ctx-1")
    first = act(client, "ctx-1")
    assert first["mode"] == "policy", first["safety"]
    assert first["derived"][CTX] == pytest.approx(NOMINAL_AIRFLOW / (120.0 * PEAK))
    # the telemetry service hands an ok estimate to the cache after its commit
    cache = client.app.state.cache  # type: ignore[attr-defined]
    cache.update_plant_context("ctx-1", vector("ok", 0.25))
    second = act(client, "ctx-1")
    assert second["derived"][CTX] == pytest.approx(0.25)
    # same readings and previous setpoints sent explicitly: only the context differs, and the policy uses it
    prev = {"previous_supply_air_temperature_setpoint": 18.0, "previous_airflow_fraction": 0.6}
    a = act(client, "ctx-1", **prev, **{CTX: 0.12})
    b = act(client, "ctx-1", **prev, **{CTX: 0.28})
    assert CTX not in a["derived"] and CTX not in b["derived"]  # the client's value wins
    assert a["setpoints"] != b["setpoints"]


def test_spec_change_moves_the_nominal_value(client: TestClient) -> None:
    put_zone(client, "ctx-2", 100.0)
    assert act(client, "ctx-2")["derived"][CTX] == pytest.approx(NOMINAL_AIRFLOW / (100.0 * PEAK))
    spec = {"mu": {"server_units": 150.0}, "psi": {"temperature_setpoint": 24.0}, "reason": "install"}
    client.post("/v1/zones/ctx-2/specs", json=spec).raise_for_status()
    assert act(client, "ctx-2")["derived"][CTX] == pytest.approx(NOMINAL_AIRFLOW / (150.0 * PEAK))


def test_a_client_value_outside_the_trained_range_falls_back(client: TestClient) -> None:
    put_zone(client, "ctx-3")
    out = act(client, "ctx-3", **{CTX: 0.9})
    assert out["mode"] == "fallback" and "out_of_range" in out["safety"]["fallback_reasons"]


def test_point_list_marks_the_context_optional(models: Path) -> None:
    from service.families.service import points

    row = next(p for p in points(load_artefact(models / "a")) if p["name"] == CTX)
    assert row["required"] is False and "online estimate" in row["description"]
    assert (row["unit"], row["min"], row["max"]) == ("kg/s/kW", LOW, HIGH)


def test_an_uncertain_sensitivity_is_not_swallowed_by_a_nominal_zero() -> None:
    """The nominal plant's 0 %/K has no relative error: without the absolute floor any doubtful estimate
    would be blended to 0; with the 3 %/K floor a 5 +- 0.2 %/K estimate (error floored at 10 %) stays near 5."""
    from service.policies.plant_context import blend

    assert blend(5.0, 0.2, 0.0) == pytest.approx(0.0, abs=1e-6)
    w_e, w_n = 1 / 0.5**2, 1 / 3.0**2
    assert blend(5.0, 0.2, 0.0, 3.0) == pytest.approx(w_e * 5.0 / (w_e + w_n))
