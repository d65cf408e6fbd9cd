"""The service installs and serves without torch: with every ``import torch`` refused, the app factory loads
the committed artefacts in models/ and answers a real action request; the numpy runtime's policies match the
torch training modules on the same weights."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from offline.common.hypernet import HyperNetwork
from policy_artefact import load_artefact, normalise_spec

ROOT = Path(__file__).resolve().parents[3]
MODELS = ROOT / "models"
FAMILIES = sorted(p.name for p in MODELS.iterdir() if (p / "manifest.json").is_file())

# Runs in a fresh interpreter: a meta-path finder refuses torch before anything else is imported.
_CHILD = r"""
import importlib.abc, json, sys, time
from pathlib import Path


class _NoTorch(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "torch":
            raise ImportError(f"torch is blocked in this test ({name})")
        return None


sys.meta_path.insert(0, _NoTorch())
try:
    import torch  # noqa: F401
except ImportError:
    pass
else:
    raise SystemExit("the torch blocker did not block")

import numpy as np
from fastapi.testclient import TestClient

import service
from policy_artefact import load_artefact
from service.app import create_app
from service.settings import Settings

models, db = Path(sys.argv[1]), sys.argv[2]
out = {"families": {}}
for fam_dir in sorted(p for p in models.iterdir() if (p / "manifest.json").is_file()):
    art = load_artefact(fam_dir)
    mu = {n: float((lo + hi) / 2) for n, lo, hi in zip(art.mu_names, art.mu_low, art.mu_high)}
    psi = {n: float((lo + hi) / 2) for n, lo, hi in zip(art.psi_names, art.psi_low, art.psi_high)}
    gen = art.generate(mu, psi)
    obs = (art.obs_low + art.obs_high) / 2
    out["families"][art.family] = {
        "mu": mu, "psi": psi, "theta": gen.theta.tolist(), "obs": obs.tolist(),
        "action": gen.action(obs).tolist(),
    }

settings = Settings(database_url=f"sqlite:///{db}", models_dir=models, auth_disabled=True)
with TestClient(create_app(settings)) as client:
    out["listed"] = [f["family"] for f in client.get("/v1/families").json()["families"]]
    art = load_artefact(models / "a")
    mu, psi = {"server_units": 120.0}, {"temperature_setpoint": 24.0}
    r = client.put("/v1/zones/z1", json={"family": "a", "spec": {"mu": mu, "psi": psi, "reason": "torch-free"}})
    assert r.status_code in (200, 201), r.text
    obs = {n: float((lo + hi) / 2) for n, lo, hi in zip(art.obs_names, art.obs_low, art.obs_high)}
    obs["zone_air_temperature"] = psi["temperature_setpoint"]  # inside the SLA band: no SLA fallback
    r = client.post("/v1/zones/z1/actions", json={"timestamp": time.time(), "observation": obs})
    assert r.status_code == 200, r.text
    out["http"] = r.json()
    out["expected"] = dict(zip(art.action_names, art.generate(mu, psi).action(np.array(list(obs.values()))).tolist()))
out["torch_loaded"] = sorted(m for m in sys.modules if m.split(".")[0] == "torch")
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def torch_free_run(tmp_path_factory: pytest.TempPathFactory) -> dict:
    if not FAMILIES:
        pytest.skip("models/ holds no committed artefacts")
    db = tmp_path_factory.mktemp("torchfree") / "svc.db"
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(MODELS), str(db)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_service_serves_committed_artefacts_with_torch_blocked(torch_free_run: dict) -> None:
    run = torch_free_run
    assert run["torch_loaded"] == []
    assert run["listed"] == FAMILIES
    act = run["http"]
    assert act["mode"] == "policy" and act["safety"]["fallback"] is False, act["safety"]
    art = load_artefact(MODELS / "a")
    for name, lo, hi in zip(art.action_names, art.act_low, art.act_high, strict=True):
        assert lo <= act["setpoints"][name] <= hi, (name, act["setpoints"][name])
    # What the policy asked for is the generated policy's own output: the served setpoint where the safety
    # layer did not act, else the first override's `requested` (the value before clamps and limits).
    asked = dict(act["setpoints"])
    for o in reversed(act["safety"]["overrides"]):
        asked[o["action"]] = o["requested"]
    for name, value in run["expected"].items():
        assert asked[name] == pytest.approx(value, abs=1e-6), name


@pytest.mark.parametrize("family", FAMILIES)
def test_numpy_runtime_matches_torch_on_committed_weights(torch_free_run: dict, family: str) -> None:
    """The torch-free child generated theta and an action; torch (the training module) agrees."""
    got = torch_free_run["families"][family]
    art = load_artefact(MODELS / family)
    spec = art.manifest.main_policy.spec(len(art.obs_names), len(art.action_names))
    hcfg = art.manifest.hypernetwork
    net = HyperNetwork(len(art.mu_names), len(art.psi_names), spec, hcfg.embed_dim, list(hcfg.hidden))
    import safetensors.torch

    net.load_state_dict(safetensors.torch.load_file(str(MODELS / family / "hypernet.safetensors")))
    mu_n = normalise_spec(np.array([got["mu"][n] for n in art.mu_names]), art.mu_low, art.mu_high)
    psi_n = normalise_spec(np.array([got["psi"][n] for n in art.psi_names]), art.psi_low, art.psi_high)
    with torch.no_grad():
        theta = net(torch.from_numpy(mu_n), torch.from_numpy(psi_n))[0].numpy()
    np.testing.assert_allclose(np.array(got["theta"]), theta, rtol=0, atol=1e-5)
    assert np.all(np.isfinite(got["action"]))
    assert np.all((art.act_low <= got["action"]) & (np.array(got["action"]) <= art.act_high))
