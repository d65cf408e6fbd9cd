"""YAML build configuration: package defaults <- family file <- budget preset <- user file <- ``key.path=value``
overrides, validated into the typed :class:`BuildConfig`.

The resolved configuration of a run is dumped beside its artefact (``resolved_config.yaml``), so a build
is reproducible from it alone (``python -m offline build --config models/a/resolved_config.yaml``).
The objective weights default to the family's own (``plant.spec.FamilySpec.objective_weights``), so the
objective is defined once, in the plant.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from plant.spec import FamilySpec, SpecError, get_family

# A family's build work folder (pools, reports, the resolved configuration) unless ``--work-dir`` says
# otherwise; the evaluation reads it (``--build-work``) while that family's artefact does not exist yet.
DEFAULT_WORK_DIR = "runs/build_{family}"


class ConfigError(ValueError):
    """A configuration file or override that cannot be used."""


class _Section(BaseModel):
    """Strict (no coercion from strings or floats to ints), closed (unknown keys are errors)."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


Days = int | float  # YAML keeps whole days as ints; the union keeps them so (the dump stays identical)


class GridConfig(_Section):
    n_mu: int = Field(ge=1)  # mu levels (installed servers)
    n_psi: int = Field(ge=1)  # psi points (SLA setpoints)


class EnvConfig(_Section):
    days: Days = Field(gt=0)  # episode length of training envs
    eval_days: Days = Field(gt=0)  # episode length for scoring / quality evaluation
    eval_seed: int  # workload/weather seed of evaluation episodes
    # plants the experts train, are scored and rolled out on (plant.group: "nominal", a training variant,
    # a mixture of the training variants "mix:<k>" or a scene path), cycled over each expert's envs; absent in configs written before it existed
    plants: list[str] = Field(default=["nominal"], min_length=1)
    # C: initial zone temperature offset from the setpoint, (low, high), of training and rollout episodes
    # (evaluation keeps the plant's default +-0.5); wide, the experts learn to recover from off-band states
    initial_spread: list[float] = Field(default=[-0.5, 0.5], min_length=2, max_length=2)
    # the policy also observes the setpoints of the last step (policy_artefact.previous_action): velocity-form
    # feedback that removes the steady offset a proportional policy has on a plant unlike its training plant
    previous_action: bool = False
    # the policy also observes the identified plant's airflow per kW of IT (policy_artefact.plant_context),
    # normalised over the training plants' range, so that it can tell the training plants apart instead of
    # learning their average; the service feeds the zone's online estimate
    plant_context: bool = False
    # which identified parameters the policy reads when `plant_context` is on (policy_artefact.plant_context
    # PARAMETERS): the airflow per kW, optionally the inlet sensitivity (changes where the optimum rides the
    # band on a plant whose IT power rises with the inlet)
    context_parameters: list[str] = Field(default=["airflow_per_it_kw"], min_length=1)

    def context_bounds(self, name: str) -> dict[str, tuple[float, float]] | None:
        """plant parameter -> (low, high) over `plants` and the family's mu range; None without context."""
        if not self.plant_context:
            return None
        from plant.group import context_bounds

        return context_bounds(get_family(name), self.plants, self.context_parameters)

    @field_validator("context_parameters")
    @classmethod
    def _known_context(cls, v: list[str]) -> list[str]:
        from policy_artefact.plant_context import AIRFLOW, PARAMETERS

        bad = [p for p in v if p not in PARAMETERS]
        if bad:
            raise ValueError(f"context_parameters {bad}: expected names of {list(PARAMETERS)}")
        if len(set(v)) != len(v):
            raise ValueError(f"context_parameters {v}: each parameter at most once")
        if AIRFLOW not in v:
            raise ValueError(f"context_parameters {v}: the airflow per kW ({AIRFLOW}) is always read")
        return v

    def family(self, name: str) -> FamilySpec:
        """The policy interface of family `name` under these settings (its observations)."""
        return get_family(name).interface(self.previous_action, self.context_bounds(name))

    @field_validator("plants")
    @classmethod
    def _no_heldout(cls, v: list[str]) -> list[str]:
        from plant.variants import assert_not_heldout, get_variant, parse_mixture

        named = [
            p for p in v if p != "nominal" and not p.endswith((".yaml", ".yml")) and parse_mixture(p) is None
        ]
        for p in named:
            get_variant(p)  # SpecError (a ValueError) names the shipped variants
        assert_not_heldout(named, "env.plants (training)")
        return v

    @field_validator("initial_spread")
    @classmethod
    def _spread(cls, v: list[float]) -> list[float]:
        if not -10.0 <= v[0] <= v[1] <= 10.0:
            raise ValueError(f"expected [low, high] C with -10 <= low <= high <= 10, got {v}")
        return v


class SlaConfig(_Section):
    temperature_tolerance: float = Field(ge=0)  # C of mean violation an expert may have
    humidity_tolerance: float = Field(ge=0)  # %RH (family c)

    def met(self, temperature_violation: float, humidity_violation: float) -> bool:
        """Whether mean violations this small count as keeping the SLA."""
        return (
            temperature_violation <= self.temperature_tolerance
            and humidity_violation <= self.humidity_tolerance
        )


class ObjectiveConfig(_Section):
    """Weights of HVAC energy and water per kWh of IT energy (defaults: the family's, from plant.spec)."""

    energy_weight: float
    water_weight: float


class LLMConfig(_Section):
    url: str | None
    model: str | None
    api_key: str | None
    timeout_s: int | float = Field(gt=0)
    retries: int = Field(ge=0)
    temperature: float = Field(ge=0)
    max_tokens: int = Field(ge=1)


class RewardConfig(_Section):
    proposer: Literal["grammar", "llm"]
    scoring: Literal["boundary", "interior"]
    iterations: int = Field(ge=1)
    candidates: int = Field(ge=1)
    top_k: int = Field(ge=1)
    train_steps: int = Field(ge=1)
    fixed_source: str | None
    seed: int
    llm: LLMConfig


class PPOConfig(_Section):
    learning_rate: float = Field(gt=0)
    n_steps: int = Field(ge=1)
    batch_size: int = Field(ge=1)
    n_epochs: int = Field(ge=1)
    gamma: float = Field(gt=0, le=1)
    gae_lambda: float = Field(ge=0, le=1)
    clip_range: float = Field(gt=0)
    ent_coef: float
    log_std_init: float
    net_arch: list[int] = Field(min_length=1)


class BaselineSearchConfig(_Section):
    levels: int = Field(ge=2)  # grid levels per action dimension
    refine: int = Field(ge=0)  # local refinement rounds
    episodes: int = Field(ge=1)  # evaluation episodes per candidate action


class ExpertsConfig(_Section):
    algo: Literal["ppo"]
    total_steps: int = Field(ge=1)
    n_envs: int = Field(ge=1)
    distil_failed: bool
    retries: int = Field(ge=0)
    ppo: PPOConfig
    baseline_search: BaselineSearchConfig


class RolloutsConfig(_Section):
    seeds: int = Field(ge=1)
    days: Days = Field(gt=0)
    noise_std: list[float] = Field(min_length=1)


class DistillConfig(_Section):
    seeds: list[int] = Field(min_length=1)
    main_hidden: list[int] = Field(min_length=1)
    embed_dim: int = Field(ge=1)
    hyper_hidden: list[int] = Field(min_length=1)
    cpn_hidden: list[int] = Field(min_length=1)
    epochs: int = Field(ge=1)
    batch_size: int = Field(ge=1)
    lr: float = Field(gt=0)
    weight_decay: float = Field(ge=0)
    patience: int = Field(ge=1)
    val_specs: int = Field(ge=1)
    val_seed: int
    dagger_rounds: int = Field(ge=0)
    dagger_noise: list[float] = Field(min_length=1)
    dagger_epochs: int = Field(ge=1)
    # which seed ships (offline.stages.select); "first" for resolved configs that predate the key
    select: Literal["first", "validation"] = "first"
    select_max_violation: float = Field(default=0.005, ge=0.0)  # C, mean over the validation episodes
    # with no seed within the bound: rank by the mean over all plants ("mean", the rule of the resolved
    # configs that predate the key) or by the worst training plant ("worst_plant")
    select_fallback: Literal["mean", "worst_plant"] = "mean"


class EvaluationConfig(_Section):
    heldout_specs: int = Field(ge=1)
    heldout_seed: int
    retrain_experts: int = Field(ge=0)


class ExecutorConfig(_Section):
    kind: Literal["local", "ray", "serial"]
    workers: int | None = Field(default=None, ge=1)
    address: str | None = None


class OutputConfig(_Section):
    dir: str
    max_pool_mb: int | float = 5  # older artefacts' resolved configs predate this key


class TeacherConfig(_Section):
    """Who labels the trajectory pools (offline.stages.teacher): the PPO experts, or the MPC planning on
    each training plant's own model (no experts are trained then)."""

    kind: Literal["experts", "mpc"] = "experts"
    margin: float = Field(default=0.15, ge=0.0, lt=1.0)  # C inside the band edge the MPC plans to
    horizon: int = Field(default=16, ge=1)  # steps of look-ahead
    block: int = Field(default=16, ge=1)  # steps per constant action of the plan
    replan: int = Field(default=4, ge=1)  # steps between plans
    samples: int = Field(default=48, ge=2)  # CEM samples per iteration
    iters: int = Field(default=4, ge=1)
    elites: int = Field(default=6, ge=1)
    dagger_seeds: int = Field(default=1, ge=1)  # episode seeds per spec of a DAgger round (teacher kind mpc)


class BuildConfig(_Section):
    """The whole build configuration (``offline/configs/default.yaml`` documents every key)."""

    family: str
    budget: str
    seed: int
    grid: GridConfig
    env: EnvConfig
    sla: SlaConfig
    objective: ObjectiveConfig
    reward: RewardConfig
    experts: ExpertsConfig
    rollouts: RolloutsConfig
    distill: DistillConfig
    evaluation: EvaluationConfig
    executor: ExecutorConfig
    output: OutputConfig
    teacher: TeacherConfig = TeacherConfig()  # absent in configs written before it existed

    def as_dict(self) -> dict[str, Any]:
        """The plain nested mapping (the YAML layout)."""
        return self.model_dump(mode="python")

    def updated(self, **sections: Mapping[str, Any]) -> BuildConfig:
        """A validated copy with keys of the named sections replaced, e.g. ``updated(grid={"n_mu": 2})``."""
        return validate_config(deep_merge(self.as_dict(), sections), "updated configuration")


def _describe(err: Mapping[str, Any]) -> str:
    path = ".".join(str(p) for p in err["loc"]) or "<root>"
    if err["type"] == "extra_forbidden":
        return f"{path}: unknown key"
    if err["type"] == "missing":
        return f"{path}: missing key"
    return f"{path}: {err['msg'][0].lower()}{err['msg'][1:]}, got {err.get('input')!r}"


def validate_config(data: Mapping[str, Any], what: str = "configuration") -> BuildConfig:
    """``data`` as a :class:`BuildConfig`; a :class:`ConfigError` names every bad key path."""
    try:
        return BuildConfig.model_validate(dict(data))
    except ValidationError as exc:
        lines = "; ".join(_describe(e) for e in exc.errors())
        raise ConfigError(f"{what}: {lines}") from None


def _read_yaml(path_or_text: Path | str, what: str) -> dict[str, Any]:
    try:
        data = yaml.safe_load(
            Path(path_or_text).read_text() if isinstance(path_or_text, Path) else path_or_text
        )
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"cannot read {what}: {exc}") from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{what} must be a YAML mapping, got {type(data).__name__}")
    return data


def _package_yaml(name: str) -> dict[str, Any]:
    res = resources.files("offline.configs").joinpath(name)
    if not res.is_file():
        return {}
    return _read_yaml(res.read_text(), f"offline/configs/{name}")


def deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def apply_override(cfg: dict[str, Any], override: str) -> None:
    """Apply ``a.b.c=value`` (value parsed as YAML) in place; the key path must already exist, so a typo
    is an error instead of a silently ignored setting."""
    if "=" not in override:
        raise ConfigError(f"override {override!r} must look like key.path=value")
    path, raw = override.split("=", 1)
    keys = [k for k in path.strip().split(".") if k]
    if not keys:
        raise ConfigError(f"override {override!r} has an empty key")
    node: Any = cfg
    for i, k in enumerate(keys[:-1]):
        if not isinstance(node, dict) or k not in node:
            raise ConfigError(f"override {override!r}: unknown key {'.'.join(keys[: i + 1])!r}")
        node = node[k]
    if not isinstance(node, dict) or keys[-1] not in node:
        raise ConfigError(f"override {override!r}: unknown key {path.strip()!r}")
    try:
        node[keys[-1]] = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise ConfigError(f"override {override!r}: bad value: {exc}") from exc


def load_config(
    family: str,
    config_file: str | Path | None = None,
    overrides: Iterable[str] = (),
    budget: str | None = None,
) -> BuildConfig:
    """The resolved configuration for ``family``: defaults <- family <- budget preset <- file <- overrides."""
    try:
        fam = get_family(family)
    except SpecError as exc:
        raise ConfigError(str(exc)) from None
    cfg = _package_yaml("default.yaml")
    if not cfg:
        raise ConfigError("offline/configs/default.yaml is missing")
    energy, water = fam.objective_weights
    cfg["objective"] = {"energy_weight": energy, "water_weight": water}
    cfg = deep_merge(cfg, _package_yaml(f"family_{fam.name}.yaml"))
    if budget and budget != "default":
        preset = _package_yaml(f"budget_{budget}.yaml")
        if not preset:
            raise ConfigError(f"unknown budget preset {budget!r} (offline/configs/budget_<name>.yaml)")
        cfg = deep_merge(cfg, preset)
        cfg["budget"] = budget
    if config_file is not None:
        cfg = deep_merge(cfg, _read_yaml(Path(config_file), str(config_file)))
    cfg["family"] = fam.name
    for o in overrides:
        apply_override(cfg, o)
    return validate_config(cfg, str(config_file) if config_file is not None else f"family {fam.name}")


def read_config(path: str | Path) -> BuildConfig:
    """A resolved configuration file as written beside an artefact, validated as it is."""
    return validate_config(_read_yaml(Path(path), str(path)), str(path))


def dump_config(cfg: BuildConfig, path: str | Path) -> None:
    Path(path).write_text(config_yaml(cfg))


def config_yaml(cfg: BuildConfig) -> str:
    """The YAML text of ``cfg`` in the layout of ``default.yaml`` (the ``resolved_config.yaml`` format)."""
    return yaml.safe_dump(cfg.as_dict(), sort_keys=False)
