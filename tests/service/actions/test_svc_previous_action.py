"""Previous-action observations in the service: filled from the setpoints last served (recent by the safety
layer's rule), else the initial rule; a client's value wins; optional for the client; batch == single."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from svc_testlib import family_dict, obs_a

from policy_artefact import Artefact
from policy_artefact.previous_action import initial_previous_action
from service.actions.inputs import complete, optional_observations

T0 = 1_800_000_000.0
STEP = 900.0
PREV_SA, PREV_AF = "previous_supply_air_temperature_setpoint", "previous_airflow_fraction"
PREVIOUS = (PREV_SA, PREV_AF)
ACTIONS = ("supply_air_temperature_setpoint", "airflow_fraction")


@pytest.fixture(scope="module")
def prev_models(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Family a with previous-action observations, family c without (an old artefact)."""
    from artefact_fixtures import make_test_artefact

    root = tmp_path_factory.mktemp("prev-models")
    small: dict[str, Any] = {"seed": 1, "hidden": (32, 32), "hyper_hidden": (64, 64)}
    make_test_artefact(root / "a", family_dict("a"), previous_actions=True, **small)
    make_test_artefact(root / "c", family_dict("c"), **small)
    return root


@pytest.fixture(scope="module")
def client(prev_models: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    from service.app import create_app
    from service.settings import Settings

    db = tmp_path_factory.mktemp("prev-db") / "registry.db"
    settings = Settings(
        database_url=f"sqlite:///{db}",
        models_dir=prev_models,
        auth_disabled=True,
        staleness_clock="zone",  # the tests pick their timestamps
    )
    with TestClient(create_app(settings)) as c:
        yield c


def zone(c: TestClient, zone_id: str) -> str:
    spec = {"mu": {"server_units": 120.0}, "psi": {"temperature_setpoint": 24.0}, "reason": "test"}
    c.put(f"/v1/zones/{zone_id}", json={"family": "a", "spec": spec}).raise_for_status()
    return zone_id


def act(c: TestClient, zone_id: str, t: float, **body: Any) -> dict[str, Any]:
    r = c.post(f"/v1/zones/{zone_id}/actions", json={"timestamp": t, "observation": obs_a(), **body})
    assert r.status_code == 200, r.text
    return r.json()


def previous(out: dict[str, Any]) -> dict[str, float]:
    return {a: out["derived"][p] for p, a in zip(PREVIOUS, ACTIONS, strict=True) if p in out["derived"]}


def test_first_step_initial_rule_then_the_setpoints_served(client: TestClient) -> None:
    z = zone(client, "pv-seq")
    first = act(client, z, T0, observation=obs_a(supply_air_temperature=17.25))
    # no last step: supply setpoint = the supply-air reading, airflow mid-range (0.3..1.0)
    assert previous(first) == {"supply_air_temperature_setpoint": 17.25, "airflow_fraction": 0.65}
    assert set(first["derived"]) == set(PREVIOUS)  # obs_a sends time of day and workload_next
    second = act(client, z, T0 + STEP)
    assert previous(second) == first["setpoints"]  # exactly what was served
    # two steps later is still recent (the safety layer's rule: within 2 control steps)
    third = act(client, z, T0 + 3 * STEP)
    assert previous(third) == second["setpoints"]
    # a gap of more than 2 steps: the initial rule again
    fourth = act(client, z, T0 + 5 * STEP + 1.0, observation=obs_a(supply_air_temperature=19.5))
    assert previous(fourth) == {"supply_air_temperature_setpoint": 19.5, "airflow_fraction": 0.65}


def test_a_fallback_steps_setpoints_are_what_the_next_step_sees(client: TestClient) -> None:
    z = zone(client, "pv-fb")
    act(client, z, T0)
    fb = act(client, z, T0 + STEP, observation=obs_a(zone_air_temperature=None), on_invalid="fallback")
    assert fb["mode"] == "fallback" and fb["safety"]["fallback_reasons"] == ["missing"]
    after = act(client, z, T0 + 2 * STEP)
    assert previous(after) == fb["setpoints"]


def test_a_sent_value_wins_and_is_converted(client: TestClient) -> None:
    celsius, fahrenheit = zone(client, "pv-c"), zone(client, "pv-f")
    for z in (celsius, fahrenheit):
        act(client, z, T0)
    sent_c = act(client, celsius, T0 + STEP, observation=obs_a(**{PREV_SA: 20.0, PREV_AF: 0.8}))
    sent_f = act(
        client,
        fahrenheit,
        T0 + STEP,
        observation=obs_a(**{PREV_SA: 68.0, PREV_AF: 0.8}),
        units={PREV_SA: "F"},
    )
    assert sent_c["derived"] == {} and sent_f["derived"] == {}  # nothing filled in
    assert sent_f["setpoints"] == sent_c["setpoints"]
    # one sent, one left out (or null): only the other one is filled, from the step served before
    half = act(client, celsius, T0 + 2 * STEP, observation=obs_a(**{PREV_SA: 20.0, PREV_AF: None}))
    assert half["derived"] == {PREV_AF: sent_c["setpoints"]["airflow_fraction"]}


def test_a_sent_value_is_range_checked(client: TestClient) -> None:
    z = zone(client, "pv-range")
    body = {"timestamp": T0, "observation": obs_a(**{PREV_SA: 200.0}), "units": {PREV_SA: "F"}}
    r = client.post(f"/v1/zones/{z}/actions", json={**body, "on_invalid": "reject"})
    assert r.status_code == 422
    assert r.json()["error"]["field"] == f"observation.{PREV_SA}"
    assert "[12, 28] C" in r.json()["error"]["message"]


def test_previous_actions_are_optional_for_the_client(client: TestClient) -> None:
    z = zone(client, "pv-opt")
    ok = act(client, z, T0, on_invalid="reject")  # no previous_* sent
    assert ok["mode"] == "policy" and set(ok["derived"]) == set(PREVIOUS)
    missing = obs_a(it_power=None)
    r = client.post(
        f"/v1/zones/{z}/actions",
        json={"timestamp": T0 + STEP, "observation": missing, "on_invalid": "reject"},
    )
    assert r.status_code == 422
    error = r.json()["error"]
    assert error["field"] == "observation.it_power" and "previous_" not in error["message"]
    assert "(+" not in error["message"]  # the one missing reading, nothing else


def test_batch_serves_like_the_single_endpoint(client: TestClient) -> None:
    single, batched = zone(client, "pv-single"), zone(client, "pv-batch")
    steps: list[tuple[float, dict[str, Any]]] = [
        (T0, {}),
        (T0 + STEP, {}),
        (T0 + 2 * STEP, {"observation": obs_a(zone_air_temperature=None), "on_invalid": "fallback"}),
        (T0 + 3 * STEP, {"observation": obs_a(**{PREV_AF: 0.9})}),
        (T0 + 7 * STEP, {}),
    ]
    for t, extra in steps:
        one = act(client, single, t, **extra)
        body = {"zone_id": batched, "timestamp": t, "observation": obs_a(), **extra}
        r = client.post("/v1/actions/batch", json={"steps": [body]})
        assert r.status_code == 200, r.text
        (got,) = r.json()["results"]
        for key in ("setpoints", "derived", "mode", "safety", "sla"):
            assert got[key] == one[key], key


def test_points_list_previous_actions_as_optional(client: TestClient) -> None:
    rows = {p["name"]: p for p in client.get("/v1/families/a/points").json()["points"]}
    for name in PREVIOUS:
        assert rows[name]["required"] is False and rows[name]["section"] == "observation"
        assert "optional" in rows[name]["description"] and "last served" in rows[name]["description"]
    assert "supply_air_temperature reading" in rows[PREV_SA]["description"]
    assert rows["zone_air_temperature"]["required"] is True
    text = client.get("/v1/families/a/points", params={"format": "csv"}).text
    by_name = {r["name"]: r for r in csv.DictReader(io.StringIO(text))}
    assert by_name[PREV_AF]["required"] == "False" and by_name["it_power"]["required"] == "True"
    old = {p["name"] for p in client.get("/v1/families/c/points").json()["points"]}
    assert not any(n.startswith("previous_") for n in old)


def _artefact(client: TestClient, family: str) -> Artefact:
    return client.app.state.registry.get(family)  # type: ignore[attr-defined,no-any-return]


def test_complete_fills_only_what_is_left_out(client: TestClient) -> None:
    art = _artefact(client, "a")
    assert optional_observations(art) >= set(PREVIOUS)
    assert not set(PREVIOUS) & {"zone_air_temperature", "it_power"}
    served = np.array([16.5, 0.42])
    obs, derived = complete(art, obs_a(), None, T0, "UTC", served)
    assert derived == {PREV_SA: 16.5, PREV_AF: 0.42} and obs[PREV_SA] == 16.5
    obs, derived = complete(art, obs_a(**{PREV_SA: 64.4}), {PREV_SA: "F"}, T0, "UTC", served)
    assert derived == {PREV_AF: 0.42} and math.isclose(obs[PREV_SA] or 0.0, 18.0)
    # cold: the contract's initial rule; a non-finite supply reading counts as none (mid-range)
    _, derived = complete(art, obs_a(supply_air_temperature=float("nan")), None, T0, "UTC")
    actions = [a.as_json() for a in art.manifest.actions]
    assert (
        derived
        == {PREV_SA: 20.0, PREV_AF: 0.65}
        == {p: v for p, v in zip(PREVIOUS, initial_previous_action(actions, {}).values(), strict=True)}
    )


def test_an_artefact_without_previous_actions_is_unchanged(client: TestClient) -> None:
    art = _artefact(client, "c")
    assert art.previous_actions == {}
    obs = {n: 0.5 * (lo + hi) for n, lo, hi in zip(art.obs_names, art.obs_low, art.obs_high, strict=True)}
    out, derived = complete(art, obs, None, T0, "UTC", np.array([1.0, 2.0, 3.0]))
    assert derived == {} and out == obs
