from __future__ import annotations

import pytest

from offline.common.types import make_grid
from offline.evaluation.budgets import FULL, QUICK
from offline.evaluation.protocol import MIN_GRID_DIST, fixed_specs, grid_distance, heldout_specs, inside
from plant.spec import FAMILIES


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_heldout_specs_inside_envelope_and_off_grid(family: str) -> None:
    fam = FAMILIES[family]
    specs = heldout_specs(fam, FULL.n_fixed_specs, FULL.n_random_specs)
    assert len(specs) >= 20
    assert len({s.key() for s in specs}) == len(specs)
    grid = make_grid(fam, 5, 5)
    for s in specs:
        fam.parse_mu(s.mu_dict), fam.parse_psi(s.psi_dict)  # inside the envelope (raises otherwise)
        assert inside(fam, s), s
        assert grid_distance(fam, s, grid) >= MIN_GRID_DIST, s
        assert s.key() not in {g.key() for g in grid}


def test_heldout_specs_are_reproducible_and_start_with_the_fixed_list() -> None:
    fam = FAMILIES["c"]
    a = heldout_specs(fam, FULL.n_fixed_specs, FULL.n_random_specs)
    b = heldout_specs(fam, FULL.n_fixed_specs, FULL.n_random_specs)
    assert [s.key() for s in a] == [s.key() for s in b]
    assert [s.key() for s in a[:8]] == [s.key() for s in fixed_specs(fam)]
    assert [s.key() for s in heldout_specs(fam, QUICK.n_fixed_specs, 0)] == [s.key() for s in a[:3]]


def test_specs_near_an_artefact_grid_are_replaced() -> None:
    fam = FAMILIES["a"]
    specs = heldout_specs(fam, 8, 0)
    kept = heldout_specs(fam, 8, 0, extra_grid=[specs[0]])
    assert specs[0].key() not in {s.key() for s in kept} and len(kept) == 8
    assert all(grid_distance(fam, s, [specs[0]]) >= MIN_GRID_DIST for s in kept)
