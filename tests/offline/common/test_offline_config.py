"""YAML configuration: layering, budget presets, overrides, and the spec grid / boundary set."""

from __future__ import annotations

import pytest

from offline.common.config import ConfigError, apply_override, load_config
from offline.common.timing import Timer
from offline.common.types import Spec, boundary_set, make_grid, random_interior
from plant.spec import get_family


def test_family_file_and_budget_layering():
    d = load_config("d")
    assert d["objective"] == {"energy_weight": 0.0, "water_weight": 1.0}
    assert d["grid"] == {"n_mu": 5, "n_psi": 5} and d["reward"]["iterations"] == 5
    f = load_config("d", budget="fast", overrides=["reward.iterations=2", "executor.kind=serial"])
    assert f["budget"] == "fast" and f["reward"]["iterations"] == 2
    assert f["experts"]["total_steps"] < d["experts"]["total_steps"]
    assert f["executor"]["kind"] == "serial"


def test_override_errors():
    cfg = load_config("a")
    with pytest.raises(ConfigError, match="unknown key"):
        apply_override(cfg, "reward.nope=1")
    with pytest.raises(ConfigError, match=r"key\.path=value"):
        apply_override(cfg, "reward.iterations")
    apply_override(cfg, "distill.seeds=[3, 4]")
    assert cfg["distill"]["seeds"] == [3, 4]


def test_user_file_merges(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("grid:\n  n_mu: 3\n")
    cfg = load_config("a", p)
    assert cfg["grid"] == {"n_mu": 3, "n_psi": 5}
    p.write_text("- not a mapping\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_config("a", p)


@pytest.mark.parametrize("family", ["a", "b", "c", "d", "e"])
def test_grid_boundary_and_heldout(family):
    fam = get_family(family)
    grid = make_grid(fam, 5, 5)
    assert len(grid) == 25 and len({s.key() for s in grid}) == 25
    b = boundary_set(fam)
    assert len(b) == 4
    for s in b:  # boundary specs are envelope corners
        for v in fam.mu:
            assert s.mu_dict[v.name] in (v.low, v.high)
    held = random_interior(fam, 20, 1, grid)
    assert len(held) == 20 and not {s.key() for s in held} & {s.key() for s in grid}
    for s in held:
        for v in (*fam.mu, *fam.psi):
            x = {**s.mu_dict, **s.psi_dict}[v.name]
            assert v.low < x < v.high
    assert Spec.from_dict(held[0].as_dict()) == held[0]


def test_timer_table_orders_paper_stages():
    t = Timer()
    with t.stage("hypernetwork training"):
        pass
    with t.stage("initialize rewards"):
        pass
    names = [k for k, _ in t.ordered()]
    assert names == ["initialize rewards", "hypernetwork training"]
    assert "total makespan" in t.table() and "total makespan" in t.as_dict()
