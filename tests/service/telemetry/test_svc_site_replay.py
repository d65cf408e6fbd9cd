"""An online estimate that agrees with the identification (issue 25): a generated trend log of a plant that
does not change (the light contained-aisle step-load variant) is identified, a site artefact is made with
the mu_estimator the site build writes (the identified IT model and its extrapolation marks), and the same
log is replayed through the telemetry endpoint of a real service: at most one regeneration a day, and the
server-unit estimate within 5 % of the identified value once a day of telemetry is in."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from artefact_fixtures import make_test_artefact
from svc_testlib import family_dict, make_zone

from offline.manifest import _mu_estimator
from plant.identify.fit import FitOptions, identify
from plant.identify.generate import simulate_log, write_log
from plant.identify.report import write_scene
from plant.identify.trendlog import load_point_map, read_trend_log
from plant.scene import load_scene
from plant.spec import get_family
from plant.variants import variant_scene

DAYS = 10.0
SITE = "a@replay"


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, float]:
    d = tmp_path_factory.mktemp("replay")
    series = simulate_log("a", variant_scene("z1-light-contained-steps", "a"), 120.0, days=DAYS, seed=11)
    path = write_log(series, d / "site.csv", seed=11, gaps=1)
    log = read_trend_log(path, load_point_map(path.with_suffix(".points.yaml")))
    ident = identify(log, load_scene("zone1"), FitOptions(holdout_days=2, bootstrap=2))
    scene = d / "replay.yaml"
    write_scene(ident, "zone1", str(path), scene)
    est = _mu_estimator(get_family("a"), scene)
    assert est is not None and {e.parameter for e in est.extrapolated} >= {"idle_fraction"}
    models = d / "models"
    make_test_artefact(models / SITE, family_dict("a"), seed=3, hidden=(32, 32), hyper_hidden=(64, 64),
                       site="replay", scene=scene, mu_estimator=est.as_json())  # fmt: skip
    a, b = ident.it_theta[:2]
    identified = load_scene(
        scene
    ).server_units  # the calibrated scene's: the fitted line's base over the peak
    assert identified == pytest.approx((a + b) / est.peak_kw_per_unit, rel=1e-4)
    return path, models, identified


def test_replayed_log_agrees_with_the_identification(site, start_service, sqlite_url) -> None:
    path, models, identified = site
    svc = start_service(sqlite_url, models)
    op, it = svc.client("operator"), svc.client("integrator")
    make_zone(op, "rep1", family=SITE, mu={"server_units": round(identified, 1)})
    log = read_trend_log(path, load_point_map(path.with_suffix(".points.yaml")))
    v = log.values
    ok = np.isfinite(v["it_power"]) & np.isfinite(v["workload_utilisation"])
    rows = np.flatnonzero(ok)
    regenerations, estimates = 0, []
    for chunk in np.array_split(rows, math.ceil(rows.size / 4)):
        samples = []
        for i in chunk:
            extra = {k: float(v[k][i]) for k in ("zone_air_temperature", "supply_air_temperature",
                                                 "outdoor_dry_bulb") if math.isfinite(v[k][i])}  # fmt: skip
            samples.append({"timestamp": float(log.time[i]), "it_power": float(v["it_power"][i]),
                            "workload_utilisation": float(min(max(v["workload_utilisation"][i], 0.0), 1.0)),
                            "extra": extra})  # fmt: skip
        r = it.post("/v1/zones/rep1/telemetry", json={"samples": samples})
        assert r.status_code == 200, r.text
        body = r.json()
        regenerations += bool(body["regenerated"])
        if log.time[chunk[-1]] - log.time[0] >= 86400.0 and body["mu_estimate"] is not None:
            estimates.append(float(body["mu_estimate"]))
    assert regenerations <= DAYS, regenerations
    est = np.array(estimates)
    assert est.size >= 200  # one per post (4 samples), days 2..10
    worst = float(np.max(np.abs(est / identified - 1.0)))
    print(
        f"replay: {regenerations} regeneration(s), estimate {est.min():.2f}..{est.max():.2f} vs {identified:.2f}"
    )
    assert worst <= 0.05, (worst, float(est.min()), float(est.max()), identified)
