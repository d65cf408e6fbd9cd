"""A site artefact (family ``a@site-x``, trained on one site's calibrated scene) over real HTTP: pinned by
the pin command, discovered and listed with its base family and site, served to zones like any family
(its own envelope, mu estimator and safety net), refused alone when its scene is tampered with; the base
family keeps serving unchanged beside it."""

from __future__ import annotations

import copy
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from artefact_fixtures import make_test_artefact
from conftest import ROOT
from svc_testlib import family_dict, obs_a

from policy_artefact.pins import PINS_FILE, manifest_sha256, read_pins

SITE = "a@site-x"
SCENE = ROOT / "plant" / "scenes" / "zone1.yaml"


def _site_family() -> dict:
    """Family a with the site's own (narrower) server envelope, so its envelope check is visibly its own."""
    fam = copy.deepcopy(family_dict("a"))
    fam["mu"][0].update(low=40.0, high=60.0)
    return fam


@pytest.fixture()
def site_models(tmp_path: Path) -> Path:
    root = tmp_path / "models"
    small = {"hidden": (32, 32), "hyper_hidden": (64, 64)}
    make_test_artefact(
        root / "a",
        family_dict("a"),
        seed=1,
        **small,
        mu_estimator={"kind": "linear_power", "idle_kw_per_unit": 0.5, "peak_kw_per_unit": 1.0},
    )
    make_test_artefact(root / SITE, _site_family(), seed=2, **small, site="site-x", scene=SCENE,
                       mu_estimator={"kind": "linear_power", "idle_kw_per_unit": 0.25, "peak_kw_per_unit": 0.5})  # fmt: skip
    (root / PINS_FILE).unlink()  # trust comes from the operator's pin command, as for a copied-in artefact
    r = subprocess.run(
        [sys.executable, "-m", "service", "pin-artefacts", "--models-dir", str(root)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0 and "pinned 2 artefact(s)" in r.stdout and f"{SITE}:" in r.stdout, r.stderr
    assert read_pins(root / PINS_FILE) == {
        "a": manifest_sha256(root / "a"),
        SITE: manifest_sha256(root / SITE),
    }
    return root


def _samples(n: float, start: float, count: int, idle: float, peak: float) -> list[dict]:
    out = []
    for i in range(count):
        u = 0.3 + 0.4 * (i % 7) / 6
        out.append({"timestamp": start + 60 * i, "it_power": n * (idle + (peak - idle) * u),
                    "workload_utilisation": u})  # fmt: skip
    return out


def test_site_artefact_served_like_a_family(start_service, sqlite_url, site_models: Path) -> None:
    svc = start_service(sqlite_url, site_models, DCOPILOT_STALENESS_CLOCK="zone")
    c, ic = svc.client("operator"), svc.client("integrator")
    assert c.get("/readyz").json()["families"] == ["a", SITE]
    fams = {f["family"]: f for f in c.get("/v1/families").json()["families"]}
    assert sorted(fams) == ["a", SITE]
    site = fams[SITE]
    assert site["base_family"] == "a" and fams["a"]["base_family"] == "a" and fams["a"]["site"] is None
    assert site["site"]["site"] == "site-x" and site["site"]["scene_file"] == "scene.yaml"
    assert len(site["site"]["scene_sha256"]) == 64 and site["mu"][0]["low"] == 40.0
    assert c.get("/v1/families/a%40site-x").json()["family"] == SITE  # the console encodes the id
    assert c.get(f"/v1/families/{SITE}/points").json()["family"] == SITE
    r = c.get("/v1/families/A@Site-X")  # family ids are exact, with a hint
    assert r.status_code == 404 and r.json()["error"]["field"] == "family"
    assert "did you mean 'a@site-x'" in r.json()["error"]["message"]

    # zones: the zone id folds to lower case, the family id stays exact
    r = c.put("/v1/zones/Site-Zone", json={"family": "A@SITE-X"})
    assert r.status_code == 404 and r.json()["error"]["field"] == "family"
    r = c.put("/v1/zones/Site-Zone", json={"family": SITE, "title": "hall at site x"})
    assert r.status_code == 201 and r.json()["id"] == "site-zone" and r.json()["family"] == SITE
    assert c.put("/v1/zones/site-zone", json={"family": "a"}).json()["error"]["field"] == "family"  # 409

    # spec posts check the site artefact's envelope (40..60 servers), not the base family's (100..150)
    body = {"mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24}, "reason": "base-sized"}
    r = c.post("/v1/zones/site-zone/specs", json=body)
    err = r.json()["error"]
    assert r.status_code == 422 and err["code"] == "outside_envelope" and err["field"] == "mu.server_units"
    assert "[40, 60]" in err["message"]
    r = c.post("/v1/zones/site-zone/specs", json={**body, "mu": {"server_units": 50}, "family": SITE})
    assert r.status_code == 201 and r.json()["inside_envelope"], r.text
    spec = r.json()
    r = c.post("/v1/zones/site-zone/specs", json={**body, "mu": {"server_units": 50}, "family": "a"})
    assert r.status_code == 422 and r.json()["error"]["field"] == "family"

    # an action through the safety layer, in the units a BMS sends
    obs = obs_a(zone_air_temperature=75.2, it_power=22000.0)  # 24 C, 22 kW
    req = {
        "timestamp": time.time(),
        "observation": obs,
        "units": {"zone_air_temperature": "degF", "it_power": "W"},
    }
    r = ic.post("/v1/zones/site-zone/actions", json=req)
    assert r.status_code == 200, r.text
    a = r.json()
    assert a["mode"] == "policy" and a["policy_id"] == spec["policy_id"] and not a["safety"]["fallback"]
    assert set(a["setpoints"]) == {"supply_air_temperature_setpoint", "airflow_fraction"}
    r = ic.post(
        "/v1/zones/site-zone/actions",
        json={**req, "timestamp": req["timestamp"] + 60, "observation": {**obs, "zone_air_temperature": None},
              "on_invalid": "fallback"},
    )  # fmt: skip
    a = r.json()  # the next step, a missing zone reading: the fallback law, as for family a
    assert (
        r.status_code == 200 and a["mode"] == "fallback" and a["safety"]["fallback_reasons"] == ["missing"]
    ), a
    meta = c.get(f"/v1/policies/{spec['policy_id']}").json()
    assert meta["family"] == SITE and meta["artefact_loaded"]

    # telemetry: the site's own mu estimator (0.25..0.5 kW per server) and envelope flag
    t0 = 1.7e9
    r = ic.post("/v1/zones/site-zone/telemetry", json={"samples": _samples(52.0, t0, 60, 0.25, 0.5)})
    out = r.json()
    assert (
        r.status_code == 200 and abs(out["mu_estimate"] - 52.0) < 1e-6 and out["mu_estimate_status"] == "ok"
    )
    r = ic.post("/v1/zones/site-zone/telemetry", json={"samples": _samples(90.0, t0 + 3600, 60, 0.25, 0.5)})
    assert r.json()["mu_estimate_status"] == "outside_envelope", r.json()

    # the base family beside it is unchanged
    r = c.put("/v1/zones/base-zone", json={"family": "a", "spec": {**body, "reason": "nominal"}})
    assert r.status_code == 201 and r.json()["active_spec"]["inside_envelope"]
    r = ic.post("/v1/zones/base-zone/actions", json={"timestamp": time.time(), "observation": obs_a()})
    assert r.status_code == 200 and r.json()["mode"] == "policy"
    metrics = c.get("/metrics").text
    assert f'family="{SITE}"' in metrics and 'family="a"' in metrics


def test_tampered_scene_refuses_the_site_alone(start_service, sqlite_url, site_models: Path) -> None:
    scene = site_models / SITE / "scene.yaml"
    scene.write_text(scene.read_text().replace("design_airflow", "design_airflow ", 1) + "\n# edited\n")
    svc = start_service(sqlite_url, site_models)
    c = svc.client("admin")
    assert [f["family"] for f in c.get("/v1/families").json()["families"]] == ["a"]
    ready = c.get("/readyz").json()
    assert ready["refused_artefacts"] == [SITE]
    assert "scene.yaml does not match its sha256" in ready["artefact_errors"][SITE]
    assert f'dcopilot_artefact_refused{{folder="{SITE}",reason="malformed"}} 1.0' in c.get("/metrics").text
    r = c.put("/v1/zones/z1", json={"family": SITE})
    assert r.status_code == 404 and r.json()["error"]["field"] == "family"


def test_misnamed_or_malformed_site_folder_is_refused(start_service, sqlite_url, site_models: Path) -> None:
    (site_models / SITE).rename(site_models / "a@site-y")  # a copy under another site's name
    bad = site_models / "a@site-x"
    shutil.copytree(site_models / "a@site-y", bad)
    m = json.loads((bad / "manifest.json").read_text())
    m["site"]["site"] = "site-z"  # the block disagrees with the id
    (bad / "manifest.json").write_text(json.dumps(m))
    svc = start_service(sqlite_url, site_models, DCOPILOT_ARTEFACT_VERIFY="off")
    ready = svc.client("admin").get("/readyz").json()
    assert ready["refused_artefacts"] == ["a@site-x", "a@site-y"]
    assert "site.site" in ready["artefact_errors"]["a@site-x"]
    assert "must be named after its family" in ready["artefact_errors"]["a@site-y"]


def test_family_columns_hold_a_site_id_on_postgresql() -> None:
    """Migration 0007: the longest site family id fits the family columns (SQLite ignores lengths)."""
    from sqlalchemy import create_engine, inspect
    from svc_testlib import postgres_url

    from service.db.migrate import upgrade

    engine = create_engine(postgres_url())
    try:
        upgrade(engine)
        for table in ("zones", "policies", "spec_revisions"):
            col = next(c for c in inspect(engine).get_columns(table) if c["name"] == "family")
            assert col["type"].length >= len("a@" + "x" * 40), table
    finally:
        engine.dispose()
