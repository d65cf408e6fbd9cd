"""End-to-end: a tiny build (2 x 2 grid, small budgets) produces an artefact that the service loader
accepts and whose generated policy beats a random policy on violation."""

from __future__ import annotations

import json

import numpy as np
import pytest

import plant
from offline.__main__ import main
from offline.common.config import load_config
from offline.common.timing import PAPER_STAGES
from offline.pipeline import build_family
from plant.spec import get_family
from policy_artefact import ArtefactError, load_artefact


def _violation(fam, gen_action, mu, psi, seed: int) -> float:
    """Mean temperature violation of one day at (mu, psi) under ``gen_action(obs_phys) -> physical``."""
    env = plant.make_env(fam.name, mu=mu, psi=psi, seed=seed, days=1)
    env.reset(seed=seed)
    tot, n, done = 0.0, 0, False
    while not done:
        a_phys = gen_action(env.last_physical_obs)
        _, _, term, trunc, info = env.step(fam.physical_to_action(a_phys))
        tot += info["temperature_violation"]
        n += 1
        done = term or trunc
    return tot / n


@pytest.fixture(scope="module")
def tiny_build(tmp_path_factory):
    root = tmp_path_factory.mktemp("build")
    cfg = load_config("a", budget="tiny", overrides=["executor.workers=2"])
    res = build_family("a", cfg, out_dir=root / "a", work_dir=root / "work", log=lambda *a: None)
    return root, res


def test_tiny_build_artefact_loads_and_beats_random(tiny_build):
    root, _ = tiny_build
    art = load_artefact(root / "a")
    m = art.manifest
    assert m.family == "a" and m.schema_version == 1
    for f in (
        "resolved_config.yaml",
        "quality_table.csv",
        "evaluation.json",
        "curves.png",
        "curves_hyper.csv",
        "seed_selection.json",
    ):
        assert f in m.files, f
    assert m.seeds.selection == "validation" and m.seeds.shipped_distillation_seed == 0
    assert {"policy training", "policy rollout", "hypernetwork training"} <= set(m.timings)
    assert set(m.timings) & set(PAPER_STAGES)
    assert (root / "a" / "cpn.safetensors").is_file() and m.cpn is not None and m.cpn.hidden
    assert m.reward_form.source and m.evaluation.summary
    assert m.build is not None and m.build.budgets is not None
    assert m.build.budgets["grid"] == {"n_mu": 2, "n_psi": 2}

    # the pipeline's own held-out comparison
    s = m.evaluation.summary
    assert s["hyper_s0"]["mean_temperature_violation"] < s["random"]["mean_temperature_violation"]

    # independently, through the service's loader and a plain gymnasium env
    fam = get_family("a")
    mu = {v.name: 0.5 * (v.low + v.high) for v in fam.mu}
    psi = {v.name: round(0.6 * v.low + 0.4 * v.high, 1) for v in fam.psi}
    gen = art.generate(mu, psi)
    rng = np.random.default_rng(0)
    v_gen = np.mean([_violation(fam, gen.action, mu, psi, 900 + k) for k in range(2)])
    v_rand = np.mean(
        [
            _violation(
                fam, lambda o: fam.action_to_physical(rng.uniform(-1, 1, len(fam.actions))), mu, psi, 900 + k
            )
            for k in range(2)
        ]
    )
    assert v_gen < v_rand, (v_gen, v_rand)


def test_tiny_build_tampered_artefact_is_refused(tiny_build, tmp_path):
    import shutil

    root, _ = tiny_build
    dest = tmp_path / "a"
    shutil.copytree(root / "a", dest)
    blob = bytearray((dest / "hypernet.safetensors").read_bytes())
    blob[-1] ^= 0x01
    (dest / "hypernet.safetensors").write_bytes(bytes(blob))
    with pytest.raises(ArtefactError, match=r"sha256|hash|tamper"):
        load_artefact(dest)


def test_failed_build_leaves_existing_artefact_untouched(tiny_build, tmp_path, monkeypatch):
    """An interrupted build (here: the evaluation stage raises) never touches a good artefact."""
    import shutil

    from offline import pipeline

    root, _ = tiny_build
    dest = tmp_path / "a"
    shutil.copytree(root / "a", dest)
    before = {p.name: p.read_bytes() for p in dest.iterdir()}

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(pipeline, "heldout_evaluation", boom)
    cfg = load_config(
        "a", budget="tiny", overrides=["executor.kind=serial", "reward.fixed_source=-hvac_power"]
    )
    with pytest.raises(KeyboardInterrupt):
        build_family("a", cfg, out_dir=dest, work_dir=tmp_path / "w", log=lambda *a: None)
    assert {p.name: p.read_bytes() for p in dest.iterdir()} == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".a.")]
    load_artefact(dest)


def test_resolved_config_beside_artefact_rebuilds(tiny_build):
    import yaml

    root, _ = tiny_build
    cfg = yaml.safe_load((root / "a" / "resolved_config.yaml").read_text())
    assert cfg["grid"] == {"n_mu": 2, "n_psi": 2} and cfg["budget"] == "tiny"
    assert load_config("a", root / "a" / "resolved_config.yaml").as_dict() == cfg


def test_cli_rejects_bad_options(capsys):
    assert main(["build", "--family", "a", "--grid", "5by5"]) == 2
    assert "5x5" in capsys.readouterr().err
    assert main(["build", "--family", "a", "--set", "no.such.key=1"]) == 2
    assert main(["build", "--family", "a", "--budget", "nope"]) == 2
    with pytest.raises(SystemExit):
        main(["build", "--family", "z"])


def test_evaluation_json_has_heldout_and_vs_expert(tiny_build):
    root, _ = tiny_build
    ev = json.loads((root / "a" / "evaluation.json").read_text())
    assert len(ev["heldout_specs"]) == 4 and "vs_retrained_expert" in ev
