"""Grammar-based evolutionary reward proposer (the default when no LLM is configured).

A genome is a set of typed terms, each with its own parameters; it renders to a reward form in the
compiler's language. Term types:

- ``temp_band``  band penalty ``-w * max(0, |T - T_sp| - (band - margin)) ** p``  (required)
- ``temp_track`` squared error to an offset target inside the band ``-w * ((T - (T_sp + off)) / band) ** 2``
- ``in_band``    bonus ``+w`` while ``|T - T_sp| <= band - margin``
- ``band_slack`` value of band slack ``+w * min(max(T - T_sp, -band), band - margin)``: pays for running the
  zone warm up to ``margin`` below the upper band edge, where the cooling costs least (issue 11: experts
  without it held the zone 0.1-0.2 C above the setpoint and spent 5-13 % more than MPC; at family a's
  nominal spec ``w=4, margin=0.2`` moved it to +0.79 C and cut HVAC energy 4.5 % at zero violation)
- ``hum_band``   humidity band penalty (families with a humidity psi; required there)
- ``energy``     ``-w * hvac_power / it_power``   (required for objective o1)
- ``water``      ``-w * water / it_energy``       (required for objective o2)

Required terms per family cannot be removed (that is the "typed" part); optional ones are added or
dropped by mutation. Each iteration keeps nothing by itself: the evolution loop passes the scored top-k
back in, and :meth:`GrammarProposer.propose` returns children made by recombination (uniform over terms)
and mutation (log-normal weight steps, margin/offset steps, exponent flips, term add/drop) of the top-k,
plus fresh random genomes for exploration.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from offline.reward.candidates import Candidate, ScoredCandidate
from offline.reward.compiler import RewardCompileError, compile_reward
from plant.spec import FamilySpec

Genome = dict[str, dict[str, float]]

# parameter ranges: (low, high, log-scale?)
_PARAMS: dict[str, dict[str, tuple[float, float, bool]]] = {
    "temp_band": {"w": (0.5, 50.0, True), "margin": (0.0, 0.6, False), "p": (1.0, 2.0, False)},
    "temp_track": {"w": (0.01, 2.0, True), "off": (-0.6, 0.9, False)},
    "in_band": {"w": (0.05, 1.0, True), "margin": (0.0, 0.5, False)},
    "band_slack": {"w": (0.2, 8.0, True), "margin": (0.05, 0.6, False)},
    # humidity excess is in %RH (a few units where temperature excess is tenths of a C): below ~0.2 the
    # term is too weak to matter next to the energy term (family c build 1 selected w=0.02 and its
    # short policies ignored humidity), so the range starts there
    "hum_band": {"w": (0.2, 5.0, True), "margin": (0.0, 3.0, False), "p": (1.0, 2.0, False)},
    "energy": {"w": (0.5, 20.0, True)},
    "water": {"w": (0.05, 5.0, True)},
}


def term_types(family: FamilySpec) -> tuple[list[str], list[str]]:
    """(required, optional) term types for ``family``."""
    required = ["temp_band"]
    optional = ["temp_track", "in_band", "band_slack"]
    if "humidity_setpoint" in family.psi_names:
        required.append("hum_band")
    if family.objective in ("energy", "energy+water"):
        required.append("energy")
    if family.objective in ("water", "energy+water"):
        required.append("water")
    if family.objective == "water":
        optional.append("energy")
    return required, optional


def _sample_param(rng: np.random.Generator, lo: float, hi: float, log: bool) -> float:
    if log:
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    return float(rng.uniform(lo, hi))


def _clean(term: str, params: dict[str, float]) -> dict[str, float]:
    out = {}
    for k, (lo, hi, _) in _PARAMS[term].items():
        v = float(np.clip(params[k], lo, hi))
        if k == "p":
            v = 2.0 if v >= 1.5 else 1.0
        out[k] = round(v, 4)
    return out


def random_term(term: str, rng: np.random.Generator) -> dict[str, float]:
    return _clean(term, {k: _sample_param(rng, *spec) for k, spec in _PARAMS[term].items()})


def random_genome(family: FamilySpec, rng: np.random.Generator) -> Genome:
    required, optional = term_types(family)
    g: Genome = {t: random_term(t, rng) for t in required}
    for t in optional:
        if rng.random() < 0.4:
            g[t] = random_term(t, rng)
    return g


def seed_genomes(family: FamilySpec) -> list[Genome]:
    """Hand-written starting points (a designer's first guesses); evolution takes it from there."""
    required, _ = term_types(family)
    base: Genome = {"temp_band": {"w": 10.0, "margin": 0.2, "p": 2.0}}
    if "hum_band" in required:
        base["hum_band"] = {"w": 1.0, "margin": 1.5, "p": 2.0}
    if "energy" in required:
        base["energy"] = {"w": 4.0}
    if "water" in required:
        base["water"] = {"w": 0.5}
    tracked = copy.deepcopy(base)
    tracked["temp_track"] = {"w": 0.1, "off": 0.5}
    slack = copy.deepcopy(base)
    slack["band_slack"] = {"w": 4.0, "margin": 0.2}
    return [base, tracked, slack]


def render(genome: Genome) -> str:
    """The reward-form source of ``genome`` (one named term per line, then their sum)."""
    lines: list[str] = []
    names: list[str] = []
    for term in ("temp_band", "temp_track", "in_band", "band_slack", "hum_band", "energy", "water"):
        if term not in genome:
            continue
        p = genome[term]
        if term == "temp_band":
            lines.append(
                f"temp_pen = -{p['w']:g} * max(0, abs(zone_air_temperature - temperature_setpoint)"
                f" - (temperature_band - {p['margin']:g})) ** {int(p['p'])}"
            )
            names.append("temp_pen")
        elif term == "temp_track":
            lines.append(
                f"track = -{p['w']:g} * ((zone_air_temperature - (temperature_setpoint + {p['off']:g}))"
                " / temperature_band) ** 2"
            )
            names.append("track")
        elif term == "in_band":
            lines.append(
                f"bonus = {p['w']:g} * (abs(zone_air_temperature - temperature_setpoint)"
                f" <= temperature_band - {p['margin']:g})"
            )
            names.append("bonus")
        elif term == "band_slack":
            lines.append(
                "slack = "
                f"{p['w']:g} * min(max(zone_air_temperature - temperature_setpoint, -temperature_band),"
                f" temperature_band - {p['margin']:g})"
            )
            names.append("slack")
        elif term == "hum_band":
            lines.append(
                f"hum_pen = -{p['w']:g} * max(0, abs(zone_relative_humidity - humidity_setpoint)"
                f" - (humidity_band - {p['margin']:g})) ** {int(p['p'])}"
            )
            names.append("hum_pen")
        elif term == "energy":
            lines.append(f"energy = -{p['w']:g} * hvac_power / max(it_power, 1)")
            names.append("energy")
        elif term == "water":
            lines.append(f"water_pen = -{p['w']:g} * water / max(it_energy, 0.1)")
            names.append("water_pen")
    lines.append(" + ".join(names))
    return "\n".join(lines)


def mutate(genome: Genome, family: FamilySpec, rng: np.random.Generator, strength: float = 0.5) -> Genome:
    required, optional = term_types(family)
    g = copy.deepcopy(genome)
    for term, params in g.items():
        for k, (lo, hi, log) in _PARAMS[term].items():
            if rng.random() > 0.6:
                continue
            if k == "p":
                params[k] = 3.0 - params[k] if rng.random() < 0.3 else params[k]
            elif log:
                params[k] = params[k] * math.exp(rng.normal(0.0, strength))
            else:
                params[k] = params[k] + rng.normal(0.0, strength * 0.25 * (hi - lo))
        g[term] = _clean(term, params)
    for t in optional:
        if rng.random() < 0.15:
            if t in g:
                del g[t]
            else:
                g[t] = random_term(t, rng)
    for t in required:
        g.setdefault(t, random_term(t, rng))
    return g


def recombine(a: Genome, b: Genome, family: FamilySpec, rng: np.random.Generator) -> Genome:
    required, optional = term_types(family)
    child: Genome = {}
    for t in (*required, *optional):
        src = [x for x in (a, b) if t in x]
        if not src:
            continue
        if t in required or len(src) == 2 or rng.random() < 0.5:
            child[t] = copy.deepcopy(src[int(rng.integers(len(src)))][t])
    return child


class GrammarProposer:
    """Evolutionary proposer over the typed term grammar."""

    name = "grammar"

    def __init__(self, family: FamilySpec, seed: int = 0) -> None:
        self.family = family
        self.rng = np.random.default_rng(seed)
        self.seen: set[str] = set()
        self.usage: dict[str, Any] = {"proposer": "grammar", "requests": 0}

    def _candidate(self, genome: Genome, iteration: int, origin: str) -> Candidate | None:
        src = render(genome)
        if src in self.seen:
            return None
        try:
            compile_reward(src, self.family)
        except RewardCompileError:  # pragma: no cover - the grammar only emits valid forms
            return None
        self.seen.add(src)
        return Candidate(source=src, origin=origin, iteration=iteration, meta={"genome": genome})

    def propose(self, n: int, history: Sequence[ScoredCandidate], iteration: int) -> list[Candidate]:
        out: list[Candidate] = []
        parents = [h.candidate.meta["genome"] for h in history if "genome" in h.candidate.meta]
        if iteration == 0 or not parents:
            for g in seed_genomes(self.family):
                c = self._candidate(g, iteration, "seed")
                if c and len(out) < n:
                    out.append(c)
        tries = 0
        while len(out) < n and tries < 200:
            tries += 1
            if parents and rng_choice(self.rng, 0.8):
                if len(parents) >= 2 and rng_choice(self.rng, 0.5):
                    i, j = self.rng.choice(len(parents), size=2, replace=False)
                    g = recombine(parents[i], parents[j], self.family, self.rng)
                    g = mutate(g, self.family, self.rng, strength=0.3)
                    origin = "recombine+mutate"
                else:
                    g = mutate(parents[int(self.rng.integers(len(parents)))], self.family, self.rng)
                    origin = "mutate"
            else:
                g = random_genome(self.family, self.rng)
                origin = "random"
            c = self._candidate(g, iteration, origin)
            if c:
                out.append(c)
        return out


def rng_choice(rng: np.random.Generator, p: float) -> bool:
    return bool(rng.random() < p)
