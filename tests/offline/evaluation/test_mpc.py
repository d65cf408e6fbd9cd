from __future__ import annotations

from offline.evaluation.base import nominal_spec
from offline.evaluation.mpc import MPCController
from offline.evaluation.protocol import simulate
from plant.baselines import best_constant_action, objective_cost
from plant.spec import get_family


def test_mpc_beats_best_constant_action_at_equal_violation() -> None:
    fam = get_family("a")
    spec = nominal_spec(fam)
    days, seed = 1.0, 0
    const = best_constant_action(fam, spec.mu_dict, spec.psi_dict, seeds=(seed,), days=days)
    assert const is not None
    ctl = MPCController(fam, horizon=16, block=16, replan=4, samples=24, iters=3, elites=5)
    r = simulate(fam, [spec], [seed], days, ctl)
    cost = float(objective_cost(fam, r.hvac_energy, r.water)[0])
    assert r.temperature_violation[0] <= const.mean_violation + 1e-3
    assert cost < const.cost


def test_mpc_copies_state_without_touching_the_real_plant() -> None:
    import numpy as np

    from plant.core import DCManager

    fam = get_family("d")
    spec = nominal_spec(fam)
    sim = DCManager(fam, [spec.mu_dict] * 2, [spec.psi_dict] * 2, days=0.1)
    for i in range(2):
        sim.reset_one(i, np.random.default_rng(i))
    ctl = MPCController(fam, horizon=4, block=4, samples=4, iters=1, elites=2)
    ctl.reset(sim)
    before = (sim.state.copy(), sim.minute.copy(), sim.step_idx.copy())
    a = ctl.act(sim, sim.physical_obs())
    assert a.shape == (2, len(fam.actions))
    np.testing.assert_array_equal(sim.state, before[0])
    np.testing.assert_array_equal(sim.minute, before[1])
    np.testing.assert_array_equal(sim.step_idx, before[2])
