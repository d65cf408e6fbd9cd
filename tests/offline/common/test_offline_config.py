"""YAML configuration: layering, budget presets, overrides, and the spec grid / boundary set."""

from __future__ import annotations

import pytest
import yaml

from offline.common.config import ConfigError, apply_override, load_config, read_config
from offline.common.timing import Timer
from offline.common.types import Spec, boundary_set, make_grid, random_interior
from plant.spec import FAMILIES, WATER_KWH_PER_L, get_family


def test_family_file_and_budget_layering():
    d = load_config("d")
    assert d.objective.model_dump() == {"energy_weight": 0.0, "water_weight": 1.0}
    assert d.grid.model_dump() == {"n_mu": 5, "n_psi": 5} and d.reward.iterations == 5
    f = load_config("d", budget="fast", overrides=["reward.iterations=2", "executor.kind=serial"])
    assert f.budget == "fast" and f.reward.iterations == 2
    assert f.experts.total_steps < d.experts.total_steps
    assert f.executor.kind == "serial"


def test_override_errors():
    cfg = load_config("a").as_dict()
    with pytest.raises(ConfigError, match="unknown key"):
        apply_override(cfg, "reward.nope=1")
    with pytest.raises(ConfigError, match=r"key\.path=value"):
        apply_override(cfg, "reward.iterations")
    apply_override(cfg, "distill.seeds=[3, 4]")
    assert cfg["distill"]["seeds"] == [3, 4]
    assert load_config("a", overrides=["distill.seeds=[3, 4]"]).distill.seeds == [3, 4]


def test_user_file_merges(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("grid:\n  n_mu: 3\n")
    cfg = load_config("a", p)
    assert cfg.grid.model_dump() == {"n_mu": 3, "n_psi": 5}
    p.write_text("- not a mapping\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_config("a", p)


@pytest.mark.parametrize("family", list(FAMILIES))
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


def test_validation_names_the_key_path_and_what_was_expected():
    with pytest.raises(ConfigError, match=r"reward\.iterations: input should be a valid integer, got 'abc'"):
        load_config("a", overrides=["reward.iterations=abc"])
    with pytest.raises(ConfigError, match=r"experts\.ppo\.gamma: input should be less than or equal to 1"):
        load_config("a", overrides=["experts.ppo.gamma=1.5"])
    with pytest.raises(ConfigError, match=r"distill\.seeds\.1: input should be a valid integer, got 1\.5"):
        load_config("a", overrides=["distill.seeds=[0, 1.5]"])
    with pytest.raises(ConfigError, match=r"reward\.proposer: input should be 'grammar' or 'llm'"):
        load_config("a", overrides=["reward.proposer=gpt"])
    with pytest.raises(ConfigError, match=r"grid\.n_mu: input should be greater than or equal to 1, got 0"):
        load_config("a", overrides=["grid.n_mu=0"])


def test_file_with_unknown_or_missing_keys_is_refused(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("grid:\n  n_mu: 3\n  n_sigma: 2\n")
    with pytest.raises(ConfigError, match=r"c\.yaml: grid\.n_sigma: unknown key"):
        load_config("a", p)
    resolved = load_config("a").as_dict()
    del resolved["distill"]["patience"]
    p.write_text(yaml.safe_dump(resolved))
    with pytest.raises(ConfigError, match=r"distill\.patience: missing key"):
        read_config(p)


def test_objective_weights_default_to_the_familys_own():
    for name, fam in FAMILIES.items():
        o = load_config(name).objective
        assert (o.energy_weight, o.water_weight) == fam.objective_weights
    assert FAMILIES["e"].objective_weights == (1.0, WATER_KWH_PER_L) and WATER_KWH_PER_L == 0.5
    assert load_config("e", overrides=["objective.water_weight=0.1"]).objective.water_weight == 0.1


def test_resolved_config_round_trips_through_the_committed_artefacts():
    """Every committed artefact's resolved configuration validates and dumps back to the same keys."""
    from pathlib import Path

    for name in FAMILIES:
        path = Path(__file__).parents[3] / "models" / name / "resolved_config.yaml"
        cfg = read_config(path)
        assert cfg.family == name
        original = yaml.safe_load(path.read_text())
        dumped = cfg.as_dict()
        dumped["output"] = {k: v for k, v in dumped["output"].items() if k in original["output"]}
        # keys added after a build default to what that build did (nominal plant, +-0.5 C starts, plain
        # observations, no plant context, the airflow per kW as its only input, PPO-expert teacher)
        later = {
            "plants": ["nominal"], "initial_spread": [-0.5, 0.5], "previous_action": False, "plant_context": False,
            "context_parameters": ["airflow_per_it_kw"],
        }  # fmt: skip
        for key, default in later.items():
            if key not in original["env"]:
                assert dumped["env"].pop(key) == default
        if "teacher" not in original:
            assert dumped.pop("teacher")["kind"] == "experts"
        if "select" not in original["distill"]:  # before seed selection: the first seed shipped
            assert dumped["distill"].pop("select") == "first"
            assert dumped["distill"].pop("select_max_violation") == 0.005
        if "select_fallback" not in original["distill"]:  # before the worst-plant rule: ranked by the mean
            assert dumped["distill"].pop("select_fallback") == "mean"
        assert dumped == original


def test_env_plants_refuse_heldout_and_unknown_variants():
    """Training plants are checked when the config is read: held-out variants and typos are refused."""
    cfg = load_config("a", overrides=["env.plants=[nominal, z1-heavy]"])
    assert cfg.env.plants == ["nominal", "z1-heavy"]
    with pytest.raises(ConfigError, match="held-out"):
        load_config("a", overrides=["env.plants=[nominal, z1-independent]"])
    with pytest.raises(ConfigError, match="unknown plant variant 'z1-hevy'"):
        load_config("a", overrides=["env.plants=[z1-hevy]"])


def test_context_parameters_name_known_plant_parameters_and_give_their_trained_range(tmp_path):
    """The policy's plant-context inputs: known names only, the airflow always; the range spans the plants."""
    p = tmp_path / "ctx.yaml"

    def load(params: str):
        p.write_text(
            "env:\n  plant_context: true\n  plants: [nominal, z1-no-idle-floor, z1-server-fans]\n"
            f"  context_parameters: {params}\n"
        )
        return load_config("a", p)

    cfg = load("[airflow_per_it_kw, inlet_sensitivity]")
    lo, hi = cfg.env.context_bounds("a")["inlet_sensitivity"]
    assert lo == 0.0 and 6.0 < hi < 7.0  # nominal 0 %/K, z1-no-idle-floor 7 %/K above 24 C, restated at 25 C
    names = [v.name for v in cfg.env.family("a").observations]
    assert names[-2:] == ["plant_airflow_per_it_kw", "plant_inlet_sensitivity"]
    with pytest.raises(ConfigError, match="expected names of"):
        load("[airflow_per_it_kw, thermal_capacity]")
    with pytest.raises(ConfigError, match="always read"):
        load("[inlet_sensitivity]")


def test_manifest_states_each_context_inputs_nominal_rule(tmp_path):
    """The manifest entry of each plant-context input carries its nominal rule: the scene's design airflow
    (kg/s) for the airflow per kW, the scene's own value (zone 1: flat IT power, 0 %/K) for the sensitivity;
    the artefact contract accepts both."""
    from offline.manifest import _obs_var
    from policy_artefact.plant_context import NOMINAL_KEYS

    p = tmp_path / "ctx.yaml"
    p.write_text(
        "env:\n  plant_context: true\n  plants: [nominal, z1-no-idle-floor]\n"
        "  context_parameters: [airflow_per_it_kw, inlet_sensitivity]\n"
    )
    fam = load_config("a", p).env.family("a")
    entries = {v.name: _obs_var(v, fam) for v in fam.observations if v.name.startswith("plant_")}
    air, sens = entries["plant_airflow_per_it_kw"], entries["plant_inlet_sensitivity"]
    assert getattr(air, NOMINAL_KEYS["airflow_per_it_kw"]) == 25.0 and air.nominal_value is None
    assert sens.nominal_value == 0.0 and sens.plant_parameter == "inlet_sensitivity"
    assert sens.low == 0.0 and 6.0 < sens.high < 7.0
