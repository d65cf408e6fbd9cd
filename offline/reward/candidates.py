"""Reward candidates and their boundary scores, shared by the proposers and the evolution stage."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NotRequired, TypedDict


@dataclass
class Candidate:
    """One proposed reward form. ``meta`` carries the proposer's own representation (the grammar genome)."""

    source: str
    origin: str  # "grammar", "llm", "seed"
    iteration: int
    uid: str = ""
    meta: dict[str, Any] = field(default_factory=dict)


@dataclass
class SpecScore:
    """A short policy's deterministic evaluation at one scoring spec."""

    spec: dict[str, Any]
    temperature_violation: float
    humidity_violation: float
    objective: float  # the family's scalar objective (lower is better), see offline.stages.evaluate
    hvac_energy: float
    water: float
    pue: float
    wue: float
    sla_met: bool

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


class CandidateSummary(TypedDict):
    """A scored candidate as recorded in ``reward_evolution.json`` and the manifest's ``reward_form``; a
    form fixed by the configuration carries only ``source``, ``fitness`` (None) and ``scores`` ([])."""

    source: str
    fitness: float | None
    scores: list[dict[str, Any]]
    uid: NotRequired[str]
    iteration: NotRequired[int]
    origin: NotRequired[str]
    sla_met_all: NotRequired[bool]
    error: NotRequired[str | None]


@dataclass
class ScoredCandidate:
    candidate: Candidate
    scores: list[SpecScore]
    fitness: float  # higher is better
    sla_met_all: bool
    error: str | None = None

    def summary(self) -> CandidateSummary:
        return {
            "uid": self.candidate.uid,
            "iteration": self.candidate.iteration,
            "origin": self.candidate.origin,
            "source": self.candidate.source,
            "fitness": self.fitness,
            "sla_met_all": self.sla_met_all,
            "error": self.error,
            "scores": [s.as_dict() for s in self.scores],
        }


def fitness_of(scores: list[SpecScore], temperature_tol: float, humidity_tol: float) -> tuple[float, bool]:
    """Rank key: candidates meeting the SLA at every scoring spec come first (ordered by mean objective);
    the others are ordered by how far they miss it (normalised excess violation), then by objective."""
    if not scores:
        return float("-inf"), False
    met = all(s.sla_met for s in scores)
    obj = sum(s.objective for s in scores) / len(scores)
    if met:
        return -obj, True
    excess = sum(
        max(0.0, s.temperature_violation - temperature_tol) / max(temperature_tol, 1e-6)
        + max(0.0, s.humidity_violation - humidity_tol) / max(humidity_tol, 1e-6)
        for s in scores
    ) / len(scores)
    return -10.0 - excess - 0.01 * obj, False
