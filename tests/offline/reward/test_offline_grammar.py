"""Grammar proposer: typed genomes render to compilable reward forms; evolution keeps required terms."""

from __future__ import annotations

import numpy as np
import pytest

from offline.reward.candidates import ScoredCandidate, SpecScore, fitness_of
from offline.reward.compiler import compile_reward
from offline.reward.grammar import GrammarProposer, mutate, random_genome, recombine, render, term_types
from plant.spec import FAMILIES, get_family


@pytest.mark.parametrize("family", list(FAMILIES))
def test_random_mutated_recombined_genomes_compile(family):
    fam = get_family(family)
    rng = np.random.default_rng(0)
    required, _ = term_types(fam)
    for _ in range(20):
        g = mutate(recombine(random_genome(fam, rng), random_genome(fam, rng), fam, rng), fam, rng)
        assert set(required) <= set(g)
        compile_reward(render(g), fam)
    if family == "c":
        assert "hum_band" in required
    if family == "d":
        assert "water" in required and "energy" not in required


def _score(viol: float, obj: float) -> SpecScore:
    return SpecScore({}, viol, 0.0, obj, 0.0, 0.0, 1.2, 2.0, viol <= 0.1)


def test_fitness_puts_sla_first_then_objective():
    ok_cheap, _ = fitness_of([_score(0.0, 0.20)], 0.1, 0.5)
    ok_dear, _ = fitness_of([_score(0.0, 0.25)], 0.1, 0.5)
    miss, met = fitness_of([_score(0.5, 0.10)], 0.1, 0.5)
    assert ok_cheap > ok_dear > miss and not met


def test_proposer_breeds_from_top_k_without_duplicates():
    fam = get_family("a")
    prop = GrammarProposer(fam, seed=1)
    first = prop.propose(4, [], 0)
    assert [c.origin for c in first[:2]] == ["seed", "seed"]
    top = [
        ScoredCandidate(c, [_score(0.0, 0.2 + 0.01 * i)], -0.2 - 0.01 * i, True) for i, c in enumerate(first)
    ]
    second = prop.propose(4, top, 1)
    assert len(second) == 4
    assert not {c.source for c in second} & {c.source for c in first}
    assert any(c.origin != "random" for c in second)
