from __future__ import annotations

import numpy as np

from offline.evaluation import pid
from offline.evaluation.base import nominal_spec
from offline.evaluation.budgets import QUICK
from plant.controllers import PIController
from plant.core import DCManager
from plant.spec import get_family


def test_vector_pi_matches_plant_pi_controller() -> None:
    for family in ("a", "c", "d"):
        fam = get_family(family)
        spec = nominal_spec(fam)
        sim = DCManager(fam, [spec.mu_dict], [spec.psi_dict], days=0.1)
        sim.reset_one(0, np.random.default_rng(0))
        vec, ref = pid.VectorPI(fam, pid.default_gains()), PIController.for_family(family)
        vec.reset(sim)
        for _ in range(6):
            obs = sim.physical_obs()
            a = vec.act(sim, obs)
            b = ref.act(dict(zip(fam.obs_names, obs[0], strict=True)), spec.psi_dict)
            np.testing.assert_allclose(a[0], [b[k] for k in fam.action_names], atol=1e-9)
            sim.set_actions(a)
            sim.step()


def test_tuning_improves_over_untuned_gains() -> None:
    fam = get_family("a")
    res = pid.tune(fam, QUICK, 1.0, 0.0)
    tuned, base = res["tuned_score"], res["untuned_score"]
    assert pid.feasible(tuned)
    assert (not pid.feasible(base)) or tuned["objective"] < base["objective"]
    # and the tuned gains keep the SLA at held-out-like specs too
    rows = pid.score_gains(fam, nominal_spec(fam), [res["gains"]], (7,), 1.0, 1.0, 0.0)
    assert rows[0]["temperature_violation"] < 0.05
