"""Closed loop over HTTP: the plant steps a zone for one simulated day against the service.

Uses ``models/a`` when the offline pipeline has shipped it, else a behaviour-cloned test artefact. The
served day must not violate the SLA beyond the artefact's own evaluation figure.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from bc_artefact import EVAL_MU, EVAL_PSI, EVAL_SEED, build_bc_artefact
from conftest import ROOT

from policy_artefact import Manifest

pytestmark = pytest.mark.slow


def _figure(manifest: Manifest) -> tuple[float, float]:
    s = manifest.evaluation.summary.get("hyper_over_seeds", {})
    return float(s.get("mean_temperature_violation", 0.1)), float(s.get("worst_temperature_violation", 1.0))


@pytest.fixture(scope="module")
def artefact_models(tmp_path_factory) -> Path:
    if (ROOT / "models" / "a" / "manifest.json").exists():
        return ROOT / "models"
    root = tmp_path_factory.mktemp("bc_models")
    build_bc_artefact(root / "a")
    return root


def test_one_day_closed_loop(start_service, sqlite_url, artefact_models):
    from plant import get_family, make_env
    from policy_artefact import load_artefact

    manifest = load_artefact(artefact_models / "a").manifest
    mean_fig, worst_fig = _figure(manifest)
    mid = lambda vs: {v.name: 0.5 * (v.low + v.high) for v in vs}  # noqa: E731
    mu = EVAL_MU if manifest.artefact_version == "bc-test" else mid(manifest.mu)
    psi = EVAL_PSI if manifest.artefact_version == "bc-test" else mid(manifest.psi)
    svc = start_service(sqlite_url, artefact_models)
    op, ic = svc.client("operator"), svc.client("integrator")
    r = op.put(
        "/v1/zones/loop", json={"family": "a", "spec": {"mu": mu, "psi": psi, "reason": "closed loop"}}
    )
    assert r.status_code == 201, r.text
    fs = get_family("a")
    env = make_env("a", mu=mu, psi=psi, seed=EVAL_SEED, days=1)
    o, _ = env.reset(seed=EVAL_SEED)
    viol, modes, meters = [], [], None
    while True:
        obs = dict(zip(fs.obs_names, fs.obs_to_physical(o).tolist(), strict=True))
        body = {"timestamp": time.time(), "observation": obs, "meters": meters}
        a = ic.post("/v1/zones/loop/actions", json=body)
        assert a.status_code == 200, a.text
        step = a.json()
        modes.append(step["mode"])
        o, _, term, trunc, info = env.step(fs.physical_to_action(step["setpoints"]))
        viol.append(info["temperature_violation"])
        meters = {"hvac_power": float(info["hvac_power"]), "water": float(info["water"])}
        if term or trunc:
            break
    assert len(viol) == 96
    assert np.mean(viol) <= mean_fig + 0.05, (np.mean(viol), mean_fig, modes)
    # The plant starts as a running one (its first supply-air reading is what the coil delivers), so the
    # whole served day, commissioning included, must stay within the artefact's own figure. (With the old
    # synthetic start, a reading 10 K below the zone, the first steps ran 0.88 C cold.)
    assert np.max(viol) <= max(worst_fig, 0.5) + 0.25, viol
    m = svc.client(None).get("/metrics").text
    assert 'dcopilot_actions_total{family="a",mode="policy"}' in m
