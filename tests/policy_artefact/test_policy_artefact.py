"""policy_artefact: layout, numpy/torch parity, artefact roundtrip, tamper refusal, atomic writes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from artefact_fixtures import make_test_artefact

from offline.common.hypernet import (
    ConditionalPolicyNetwork,
    HyperNetwork,
    gaussian_nll,
    init_main_policy_theta,
    main_policy_forward,
)
from plant.spec import get_family
from policy_artefact import (
    ArtefactError,
    MainPolicy,
    MainPolicySpec,
    NumpyHyperNetwork,
    SpecInputError,
    atomic_io,
    load_artefact,
    normalise_spec,
    write_artefact,
)
from policy_artefact.pins import PINS_FILE


def family_dict(name: str) -> dict:
    return get_family(name).as_dict()


def test_param_layout_and_count():
    spec = MainPolicySpec(obs_dim=9, act_dim=2)
    names = [n for n, _ in spec.param_layout()]
    assert names == ["l0.weight", "l0.bias", "l1.weight", "l1.bias", "mu.weight", "mu.bias", "log_std"]
    shapes = dict(spec.param_layout())
    assert shapes["l0.weight"] == (64, 9) and shapes["mu.weight"] == (2, 64) and shapes["log_std"] == (2,)
    assert spec.n_params == 64 * 9 + 64 + 64 * 64 + 64 + 2 * 64 + 2 + 2
    with pytest.raises(ValueError):
        MainPolicySpec(9, 2, activation="sigmoid")
    with pytest.raises(ValueError):
        MainPolicySpec(0, 2)


def test_normalise_spec_numpy_and_torch():
    np.testing.assert_allclose(normalise_spec([100.0, 125.0, 150.0], 100.0, 150.0), [-1, 0, 1])
    t = normalise_spec(torch.tensor([[22.0], [27.0]]), [22.0], [27.0])
    assert isinstance(t, torch.Tensor)
    np.testing.assert_allclose(t.numpy().ravel(), [-1, 1])


def _random_net(seed: int = 0, obs_dim: int = 11, act_dim: int = 3) -> HyperNetwork:
    torch.manual_seed(seed)
    net = HyperNetwork(1, 2, MainPolicySpec(obs_dim, act_dim), embed_dim=32, hidden=(256, 256))
    with torch.no_grad():
        torch.nn.init.uniform_(net.head.weight, -0.05, 0.05)
    return net


def test_numpy_matches_torch():
    net = _random_net()
    np_net = NumpyHyperNetwork.from_tensors(net.state_dict())
    rng = np.random.default_rng(0)
    mu = rng.uniform(-1, 1, (5, 1)).astype(np.float32)
    psi = rng.uniform(-1, 1, (5, 2)).astype(np.float32)
    obs = rng.uniform(-1, 1, (5, 11)).astype(np.float32)
    with torch.no_grad():
        theta_t = net(torch.from_numpy(mu), torch.from_numpy(psi))
        mean_t, log_std_t = main_policy_forward(theta_t, torch.from_numpy(obs), net.spec)
    theta_b = np_net.generate_batch(mu, psi)
    np.testing.assert_allclose(theta_b, theta_t.numpy(), atol=1e-5, rtol=1e-5)
    for i in range(5):
        theta = np_net.generate(mu[i], psi[i])
        assert theta.dtype == np.float32 and theta.shape == (net.spec.n_params,)
        np.testing.assert_allclose(theta, theta_t[i].numpy(), atol=1e-5, rtol=1e-5)
        pol = MainPolicy(theta, net.spec)
        np.testing.assert_allclose(pol.mean(obs[i]), mean_t[i].numpy(), atol=1e-5, rtol=1e-5)
        np.testing.assert_allclose(pol.log_std, log_std_t[i].numpy(), atol=1e-6)
    # batched main-policy forward agrees with per-row
    pol = MainPolicy(np_net.generate(mu[0], psi[0]), net.spec)
    np.testing.assert_allclose(pol.mean(obs), np.stack([pol.mean(o) for o in obs]), atol=1e-6)


def test_hypernet_init_is_a_sane_policy():
    torch.manual_seed(0)
    net = HyperNetwork(1, 1, MainPolicySpec(9, 2))
    with torch.no_grad():
        theta = net(torch.zeros(4, 1), torch.linspace(-1, 1, 4).unsqueeze(1))
        mean, log_std = main_policy_forward(theta, torch.rand(4, 9) * 2 - 1, net.spec)
    assert mean.abs().max() < 0.2  # near the middle of the action range
    assert torch.allclose(log_std, torch.zeros_like(log_std), atol=0.05)
    base = init_main_policy_theta(net.spec)
    assert base.shape == (net.spec.n_params,)


def test_main_policy_forward_shared_theta_and_nll_gradients():
    net = _random_net()
    obs = torch.rand(8, 11) * 2 - 1
    theta = net(torch.zeros(1), torch.zeros(2))[0]
    mean, log_std = main_policy_forward(theta, obs, net.spec)
    assert mean.shape == (8, 3) and log_std.shape == (8, 3)
    loss = gaussian_nll(mean, log_std, torch.zeros(8, 3))
    loss.backward()
    assert net.head.weight.grad is not None and torch.isfinite(net.head.weight.grad).all()
    # NLL of a standard normal at its mean
    val = gaussian_nll(torch.zeros(1, 2), torch.zeros(1, 2), torch.zeros(1, 2))
    assert val.item() == pytest.approx(np.log(2 * np.pi), rel=1e-6)


def test_cpn_shapes():
    cpn = ConditionalPolicyNetwork(1, 2, 11, 3, hidden=(64, 64))
    mean, log_std = cpn(torch.zeros(4, 1), torch.zeros(4, 2), torch.zeros(4, 11))
    assert mean.shape == (4, 3) and log_std.shape == (4, 3)
    mean, _ = cpn(torch.zeros(1), torch.zeros(2), torch.zeros(4, 11))
    assert mean.shape == (4, 3)


def test_production_sized_main_policy() -> None:
    """The production layout (13 obs -> 64 -> 64 -> 4 with a Gaussian head) has ~5,000 parameters, so one
    generation is a 256 -> ~5,000 matmul; its speed is measured by scripts/bench_service.py, not here."""
    spec = MainPolicySpec(13, 4)
    assert 4000 < spec.n_params < 6000


# --- artefacts -------------------------------------------------------------------------------------------


def test_roundtrip(tmp_path: Path):
    fam = family_dict("c")
    art = make_test_artefact(tmp_path / "c", fam, seed=3)
    again = load_artefact(tmp_path / "c")
    assert again.version_hash == art.version_hash and len(art.version_hash) == 64
    m = again.manifest
    assert m.schema_version == 1 and m.family == "c"
    assert again.obs_names == [v["name"] for v in fam["observations"]]
    assert again.psi_names == ["temperature_setpoint", "humidity_setpoint"]
    assert set(m.files) == {"hypernet.safetensors"}
    assert m.sla.humidity_band == 5.0
    assert m.mu_estimator is not None and m.mu_estimator.kind == "linear_power"
    pol = again.generate({"server_units": 120}, {"temperature_setpoint": 24, "humidity_setpoint": 50})
    obs = np.array([0.5 * (v["low"] + v["high"]) for v in fam["observations"]])
    a = pol.action(obs)
    assert a.shape == (3,)
    assert np.all(a >= again.act_low) and np.all(a <= again.act_high)
    # same seed -> same weights; different spec -> different weights
    pol2 = art.generate({"server_units": 120}, {"temperature_setpoint": 24, "humidity_setpoint": 50})
    np.testing.assert_array_equal(pol.theta, pol2.theta)
    pol3 = art.generate({"server_units": 150}, {"temperature_setpoint": 27, "humidity_setpoint": 55})
    assert np.abs(pol3.theta - pol.theta).max() > 1e-3


def test_torch_weights_roundtrip_parity(tmp_path: Path):
    """Write a torch HyperNetwork through write_artefact and check the loaded numpy runtime matches it."""
    fam = family_dict("a")
    torch.manual_seed(1)
    net = HyperNetwork(1, 1, MainPolicySpec(len(fam["observations"]), len(fam["actions"])))
    manifest = json.loads((make_test_artefact(tmp_path / "tmpl", fam, 0).path / "manifest.json").read_text())
    for k in ("files", "schema_version"):
        manifest.pop(k)
    cpn = ConditionalPolicyNetwork(1, 1, len(fam["observations"]), 2)
    manifest["cpn"] = cpn.config()
    art = write_artefact(
        tmp_path / "a",
        manifest,
        {"hypernet": net.state_dict(), "cpn": cpn.state_dict()},
        extra_files={"evaluation.md": b"# report\n"},
    )
    assert set(art.files) == {"hypernet.safetensors", "cpn.safetensors", "evaluation.md"}
    mu, psi = {"server_units": 137.0}, {"temperature_setpoint": 23.5}
    pol = art.generate(mu, psi)
    with torch.no_grad():
        theta = net(
            torch.tensor([normalise_spec([137.0], [100.0], [150.0])[0]]),
            torch.tensor([normalise_spec([23.5], [22.0], [27.0])[0]]),
        )[0]
    np.testing.assert_allclose(pol.theta, theta.numpy(), atol=1e-5)


def test_spec_input_errors(tmp_path: Path):
    art = make_test_artefact(tmp_path / "a", family_dict("a"), 0)
    with pytest.raises(SpecInputError) as e:
        art.generate({"servers": 120}, {"temperature_setpoint": 24})
    assert e.value.field == "mu.servers"
    with pytest.raises(SpecInputError) as e:
        art.generate({"server_units": float("nan")}, {"temperature_setpoint": 24})
    assert e.value.field == "mu.server_units"
    with pytest.raises(SpecInputError):
        art.generate({"server_units": 120}, {})
    with pytest.raises(SpecInputError):
        art.generate({"server_units": "120"}, {"temperature_setpoint": 24})
    assert art.envelope_violations({"server_units": 120}, {"temperature_setpoint": 24}) == []
    out = art.envelope_violations({"server_units": 160}, {"temperature_setpoint": 24})
    assert len(out) == 1 and "server_units" in out[0] and "envelope" in out[0]


def test_tampered_or_missing_file_refused(tmp_path: Path):
    art = make_test_artefact(tmp_path / "a", family_dict("a"), 0)
    wpath = art.path / "hypernet.safetensors"
    data = bytearray(wpath.read_bytes())
    data[-1] ^= 0x01
    wpath.write_bytes(bytes(data))
    with pytest.raises(ArtefactError) as e:
        load_artefact(art.path)
    assert e.value.file == "hypernet.safetensors" and "sha256" in str(e.value)
    wpath.unlink()
    with pytest.raises(ArtefactError) as e:
        load_artefact(art.path)
    assert e.value.file == "hypernet.safetensors" and "missing" in str(e.value)


def test_manifest_validation(tmp_path: Path):
    art = make_test_artefact(tmp_path / "a", family_dict("a"), 0)
    mpath = art.path / "manifest.json"
    good = json.loads(mpath.read_text())

    def check(mutate, needle):
        m = json.loads(json.dumps(good))
        mutate(m)
        mpath.write_text(json.dumps(m))
        with pytest.raises(ArtefactError) as e:
            load_artefact(art.path)
        assert needle in str(e.value), str(e.value)

    check(lambda m: m.update(schema_version=2), "schema_version")
    check(lambda m: m.pop("normalisation"), "normalisation")
    check(lambda m: m["actions"][0].pop("conservative"), "conservative")
    check(lambda m: m["actions"][0].update(conservative=99.0), "outside")
    check(lambda m: m["normalisation"]["obs_std"].__setitem__(0, 0.0), "obs_std")
    check(lambda m: m["normalisation"]["obs_mean"].pop(), "obs_mean")
    check(lambda m: m["main_policy"].update(hidden=[32, 32]), "hypernet.safetensors")
    check(lambda m: m["files"].update({"../x": "0" * 64}), "not allowed")
    check(lambda m: m["mu"][0].update(low=200.0), "high must exceed low")
    mpath.write_text("{not json")
    with pytest.raises(ArtefactError, match="JSON"):
        load_artefact(art.path)
    mpath.unlink()
    with pytest.raises(ArtefactError, match="missing"):
        load_artefact(art.path)


def test_atomic_write_failure_keeps_old(tmp_path: Path, monkeypatch):
    fam = family_dict("a")
    old = make_test_artefact(tmp_path / "a", fam, 0)
    before = {p.name: p.read_bytes() for p in old.path.iterdir()}

    # 1. failure mid-write (after the weights file, before the manifest)
    real = atomic_io.write_synced
    calls = {"n": 0}

    def flaky(path, data):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError("disk full (simulated)")
        real(path, data)

    monkeypatch.setattr(atomic_io, "write_synced", flaky)
    with pytest.raises(OSError, match="simulated"):
        make_test_artefact(tmp_path / "a", fam, 1)
    monkeypatch.setattr(atomic_io, "write_synced", real)
    assert {p.name: p.read_bytes() for p in old.path.iterdir()} == before
    assert load_artefact(tmp_path / "a").version_hash == old.version_hash

    # 2. failure during the final swap
    def boom(tmp, dest):
        raise OSError("rename failed (simulated)")

    monkeypatch.setattr(atomic_io, "swap_into_place", boom)
    with pytest.raises(OSError, match="simulated"):
        make_test_artefact(tmp_path / "a", fam, 2)
    monkeypatch.undo()
    assert load_artefact(tmp_path / "a").version_hash == old.version_hash

    # 3. an invalid manifest never replaces a good artefact
    bad = old.manifest.to_json()
    bad.pop("normalisation")
    with pytest.raises(ArtefactError):
        write_artefact(tmp_path / "a", bad, {"hypernet": {}})
    assert load_artefact(tmp_path / "a").version_hash == old.version_hash

    # no temporary folders are left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", PINS_FILE]  # no temporary leftovers

    # 4. a successful overwrite replaces the artefact completely
    new = make_test_artefact(tmp_path / "a", fam, 5)
    assert new.version_hash != old.version_hash
    assert load_artefact(tmp_path / "a").manifest.artefact_version == "test-5"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", PINS_FILE]  # no temporary leftovers


def test_swap_fallback_without_renameat2(tmp_path: Path, monkeypatch):
    fam = family_dict("a")
    make_test_artefact(tmp_path / "a", fam, 0)
    monkeypatch.setattr(atomic_io, "exchange", lambda a, b: False)
    new = make_test_artefact(tmp_path / "a", fam, 7)
    assert load_artefact(tmp_path / "a").version_hash == new.version_hash
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", PINS_FILE]  # no temporary leftovers
