"""The transfer table with the meta-RL baselines: MAML adapts on the plant it serves, PEARL infers there."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from offline.evaluation import transfer


@pytest.fixture
def two_plants(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(
        transfer,
        "plants_of",
        lambda family, split: [("nominal", "nominal"), ("z1-light-contained-steps", "heldout")],
    )


def test_meta_rl_rows_on_each_plant_stamped(tiny_models: Path, tmp_path: Path, two_plants: None) -> None:
    from policy_artefact import load_artefact

    s = transfer.TransferSettings(
        models=tiny_models, results=tmp_path / "none", seeds=(0,), days=0.5, meta_rl=True, budget="smoke"
    )
    rows = transfer.write_family("a", s, tmp_path / "out", cache=tmp_path / "cache", command="the command")
    got = {(r["plant"], r["method"]) for r in rows}
    for plant in ("nominal", "z1-light-contained-steps"):
        assert {(plant, m) for m in ("dcopilot", "pid", "maml", "pearl")} <= got
    for r in rows:
        assert (
            r["mean_violation"] >= 0 and r["worst_step"] >= r["mean_violation"] and 0 <= r["out_of_band"] <= 1
        )
    art = load_artefact(tiny_models / "a")
    md = (tmp_path / "out" / "transfer_a.md").read_text()
    assert f"{art.artefact_version} ({art.version_hash[:12]}); made by `the command`" in md
    assert (tmp_path / "out" / "transfer_a.png").stat().st_size > 0


def test_maml_adapts_on_the_plant_it_serves(tiny_models: Path, tmp_path: Path) -> None:
    """The same spec and seed adapted on two plants gives two policies: the experience came from each."""
    from offline.evaluation import maml
    from offline.evaluation.budgets import get_budget
    from offline.evaluation.runner import make_context

    ctx = make_context(
        "a", get_budget("smoke"), tiny_models, tmp_path / "cache", tmp_path / "work", log=lambda _: None
    )
    spec = ctx.specs[0]
    nominal, light = (maml.on_plant(ctx, p).make([spec]) for p in ("nominal", "z1-light-contained-steps"))
    for ctl in (nominal, light):
        ctl.reset(None)  # adapts the spec (reset reads no plant state)
    assert nominal.thetas.shape == light.thetas.shape == (1, ctx.mspec().n_params)
    assert not np.allclose(nominal.thetas, light.thetas)
