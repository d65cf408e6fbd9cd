"""Artefact integrity over HTTP: tampered, unpinned, malformed, misnamed and manifest-less folders are each
refused alone (with the reason in /readyz, the log and a metric); the good family keeps serving."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ROOT
from svc_testlib import make_zone, obs_a

from policy_artefact.pins import PINS_FILE, manifest_sha256, pin, read_pins


def _edit_manifest(folder: Path, fn) -> None:
    p = folder / "manifest.json"
    m = json.loads(p.read_text())
    fn(m)
    p.write_text(json.dumps(m, indent=2))


def _copy(src: Path, dest: Path, family: str | None = None) -> Path:
    shutil.copytree(src, dest)
    if family is not None:
        _edit_manifest(dest, lambda m: m.update(family=family))
    return dest


@pytest.fixture()
def hostile_models(tmp_path: Path, models_dir: Path) -> Path:
    root = tmp_path / "models"
    root.mkdir()
    a = _copy(models_dir / "a", root / "a")
    c = _copy(models_dir / "c", root / "c")
    pin(root / PINS_FILE, {"a": manifest_sha256(a), "c": manifest_sha256(c)})

    def raise_bound(m: dict) -> None:  # the probe's edit: an observation bound 45 -> 95
        m["observations"][0]["high"] = 95.0

    _edit_manifest(c, raise_bound)  # tampered: manifest edited after pinning
    b = _copy(a, root / "b", "b")
    pin(root / PINS_FILE, {"b": manifest_sha256(b)})
    weights = b / "hypernet.safetensors"  # consistent tamper: weights and their hash changed together
    data = bytearray(weights.read_bytes())
    data[-1] ^= 0x01
    weights.write_bytes(bytes(data))
    _edit_manifest(b, lambda m: m["files"].update({"hypernet.safetensors": hashlib.sha256(data).hexdigest()}))
    _copy(a, root / "d", "d")  # well-formed but never pinned
    e = _copy(a, root / "e", "e")
    _edit_manifest(e, lambda m: m["hypernetwork"].update(embed_dim="x"))  # malformed field
    pin(root / PINS_FILE, {"e": manifest_sha256(e)})
    _copy(a, root / "0a")  # a copied folder that would shadow 'a'
    z = _copy(a, root / "z")
    (z / "manifest.json").rename(z / "manifest.json.bak")  # a renamed manifest
    return root


def test_bad_artefacts_are_refused_alone(start_service, sqlite_url, hostile_models: Path) -> None:
    svc = start_service(sqlite_url, hostile_models)
    c = svc.client("admin")
    fams = c.get("/v1/families").json()
    assert [f["family"] for f in fams["families"]] == ["a"]
    ready = c.get("/readyz")
    assert ready.status_code == 503 and ready.json()["database"] == "ok"
    assert ready.json()["refused_artefacts"] == ["0a", "b", "c", "d", "e", "z"]
    errors = ready.json()["artefact_errors"]
    assert "the artefact changed since it was pinned" in errors["c"] and "pinned" in errors["b"]
    assert "not pinned" in errors["d"] and "pin-artefacts" in errors["d"]
    assert "hypernetwork.embed_dim must be a positive integer" in errors["e"]
    assert "must be named after its family" in errors["0a"]
    assert "no manifest.json" in errors["z"]
    metrics = c.get("/metrics").text
    for folder, reason in [("0a", "misnamed"), ("b", "tampered"), ("c", "tampered"), ("d", "unpinned"),
                           ("e", "malformed"), ("z", "no_manifest")]:  # fmt: skip
        assert f'dcopilot_artefact_refused{{folder="{folder}",reason="{reason}"}} 1.0' in metrics
    log = svc.log.read_text()
    assert "artefact folder" in log and "refused (tampered)" in log
    make_zone(c, "ok-zone")  # the pinned family serves as usual
    r = c.post("/v1/zones/ok-zone/actions", json={"timestamp": time.time(), "observation": obs_a()})
    assert r.status_code == 200 and r.json()["mode"] == "policy"


def test_verify_off_serves_unpinned_in_development(start_service, sqlite_url, hostile_models) -> None:
    svc = start_service(sqlite_url, hostile_models, DCOPILOT_ARTEFACT_VERIFY="off")
    fams = [f["family"] for f in svc.client("admin").get("/v1/families").json()["families"]]
    assert fams == ["a", "b", "c", "d"]  # still never the malformed, misnamed or manifest-less ones


def test_pin_command_and_committed_pins(tmp_path: Path, models_dir: Path) -> None:
    root = tmp_path / "m"
    _copy(models_dir / "a", root / "a")
    r = subprocess.run(
        [sys.executable, "-m", "service", "pin-artefacts", "--models-dir", str(root)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0 and "pinned 1 artefact(s)" in r.stdout, r.stderr
    assert read_pins(root / PINS_FILE) == {"a": manifest_sha256(root / "a")}
    committed = ROOT / "models"
    if (committed / "a" / "manifest.json").is_file():  # the shipped models load by default
        pins = read_pins(committed / PINS_FILE)
        for folder in sorted(p for p in committed.iterdir() if (p / "manifest.json").is_file()):
            assert pins[folder.name] == manifest_sha256(folder), folder
