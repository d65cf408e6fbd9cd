"""The manifest's provenance sections: how an artefact was built and evaluated. Nothing serves from them
but the offline evaluation and the family view; typed so that they are documented and checked, with extra
keys kept as everywhere in the manifest."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from policy_artefact.manifest_types import Finite, Section


class SpecPoint(Section):
    mu: dict[str, Finite]
    psi: dict[str, Finite]


class TrainedEnvelope(Section):
    """The build's envelope and the specs it trained and validated on (provenance)."""

    mu: dict[str, list[Finite]] = Field(default_factory=dict, description="name -> [low, high]")
    psi: dict[str, list[Finite]] = Field(default_factory=dict, description="name -> [low, high]")
    grid: list[SpecPoint] = Field(default_factory=list)
    validation_specs: list[SpecPoint] = Field(default_factory=list)


class RewardForm(Section):
    """The selected reward expression and how it was chosen (provenance)."""

    source: str | None = None
    fitness: float | None = None
    sla_met_all: bool | None = None
    scores: list[Any] | dict[str, Any] | None = None
    proposer: str | None = None
    scoring: Any = None
    top_k: list[dict[str, Any]] = Field(default_factory=list)
    candidates_scored: int | None = None
    llm_usage: dict[str, Any] = Field(default_factory=dict)


class Seeds(Section):
    build: int | None = None
    reward: int | None = None
    distillation: list[int] = Field(default_factory=list)
    shipped_distillation_seed: int | None = None
    shipped_cpn_seed: int | None = None
    selection: str | None = None
    selection_fallback: str | None = None
    eval_seed: int | None = None


class Evaluation(Section):
    """The build's held-out evaluation summary (``summary`` : policy -> metric -> value)."""

    summary: dict[str, dict[str, Any]] = Field(default_factory=dict)
    vs_retrained_expert: dict[str, Any] = Field(default_factory=dict)
    n_heldout_specs: int | None = None
    experts: dict[str, Any] = Field(default_factory=dict)
    distillation: dict[str, Any] = Field(default_factory=dict)
    files: list[str] = Field(default_factory=list)


class Executor(Section):
    kind: str
    workers: int | None = None


class Build(Section):
    """How the artefact was built: command, executor, budgets, resolved configuration, training plants."""

    command: str | None = None
    executor: Executor | None = None
    budgets: dict[str, Any] | None = None
    config_file: str | None = None
    finished_at: str | None = None
    plants: list[str] | None = None
