"""Seed selection (offline.stages.select): the cheapest seed that holds the SLA on the validation specs over
every training plant ships; with none holding it, the least violating one."""

from __future__ import annotations

import numpy as np
import pytest

from offline.common.config import load_config
from offline.common.types import Spec
from offline.stages.distill import Distilled, DistilledModel
from offline.stages.evaluate import PolicyFactory
from offline.stages.select import SeedScore, Selection, pick, score_models
from plant.spec import get_family


def _score(name: str, tv: float, obj: float, hv: float = 0.0, eligible: bool | None = None) -> SeedScore:
    ok = tv <= 0.02 and hv <= 0.1 if eligible is None else eligible
    return SeedScore(name, int(name[-1]), tv, 2 * tv, hv, obj, ok)


def test_pick_takes_the_cheapest_seed_that_holds_the_sla() -> None:
    scores = [
        _score("hyper_s0", 0.0, 0.236),
        _score("hyper_s1", 0.05, 0.230),
        _score("hyper_s2", 0.01, 0.233),
    ]
    assert pick(scores) == 2  # s1 is cheaper but out of the SLA
    assert pick([_score("hyper_s0", 0.0, 0.2), _score("hyper_s1", 0.0, 0.2)]) == 0  # ties: the first


def test_pick_falls_back_to_the_least_violating_counting_humidity() -> None:
    scores = [_score("cpn_s0", 0.2, 0.1), _score("cpn_s1", 0.1, 0.3, hv=1.0), _score("cpn_s2", 0.15, 0.2)]
    assert not any(s.eligible for s in scores)
    assert pick(scores) == 2  # s1: 0.1 C + 1.0 %RH / 5 = 0.3 > 0.15


def test_pick_worst_plant_prefers_the_seed_that_holds_every_plant() -> None:
    """None eligible: s0 has the lower mean but one plant far out of band (an operator's plant may be that
    one); s1 is a little out everywhere. ``mean`` picks s0, ``worst_plant`` s1; an unknown rule names the key."""

    def score(name: str, per_plant: dict[str, float]) -> SeedScore:
        tv = sum(per_plant.values()) / len(per_plant)
        return SeedScore(name, int(name[-1]), tv, 1.0, 0.0, 1.0, False, per_plant)

    scores = [
        score("hyper_s0", {"nominal": 0.0, "z1-light": 0.0, "z1-no-idle-floor": 0.03}),
        score("hyper_s1", {"nominal": 0.012, "z1-light": 0.012, "z1-no-idle-floor": 0.012}),
    ]
    assert scores[0].violation < scores[1].violation
    assert scores[0].worst_plant_violation == 0.03 and scores[1].worst_plant_violation == 0.012
    assert pick(scores, "mean") == 0
    assert pick(scores, "worst_plant") == 1
    with pytest.raises(ValueError, match="select_fallback"):
        pick(scores, "median")


def _model(kind: str, seed: int) -> DistilledModel:
    return DistilledModel(kind, seed, {}, {}, [], 0, 0.0, 0, 0, 0.0)  # type: ignore[arg-type]


def test_apply_puts_the_selected_models_first_and_keeps_the_rest() -> None:
    d = Distilled(hyper=[_model("hyper", s) for s in (0, 1, 2)], cpn=[_model("cpn", s) for s in (0, 1, 2)])
    sel = Selection("validation", 0.02, "mean", ["nominal"], 4, [], [], hyper_index=2, cpn_index=1)
    out = sel.apply(d)
    assert [m.seed for m in out.hyper] == [2, 0, 1] and [m.seed for m in out.cpn] == [1, 0, 2]


def test_score_models_ranks_real_episodes_on_every_plant() -> None:
    """Three constant policies of family a on two training plants (same episodes): 16 C at 70 % airflow
    and 16 C at 60 % both hold the band, the second for less energy; 18 C at 60 % is cheaper still and runs
    the zone about 1 C above the band. The cheapest that holds the band is picked."""
    fam = get_family("a")
    cfg = load_config("a", budget="tiny", overrides=["env.plants=[nominal, z1-light]", "env.eval_days=0.5"])

    def const(supply: float, airflow: float) -> PolicyFactory:
        a = fam.physical_to_action(np.array([supply, airflow]))
        return lambda which: lambda obs: np.tile(a, (obs.shape[0], 1))

    specs = [Spec.make({"server_units": 140.0}, {"temperature_setpoint": 23.0})]
    pols = {"hyper_s0": const(16.0, 0.7), "hyper_s1": const(16.0, 0.6), "hyper_s2": const(18.0, 0.6)}
    scores = score_models(fam, cfg, specs, pols, {"hyper_s0": 0, "hyper_s1": 1, "hyper_s2": 2})
    high, low, warm = scores
    assert high.eligible and low.eligible and high.mean_temperature_violation == 0.0
    assert low.mean_objective < high.mean_objective - 0.01
    assert (
        not warm.eligible and warm.mean_temperature_violation > 0.5 and warm.worst_temperature_violation > 1.0
    )
    assert warm.mean_objective < low.mean_objective  # cheaper, which is why the SLA gates first
    assert set(warm.plant_violation) == {"nominal", "z1-light"}
    assert np.isclose(np.mean(list(warm.plant_violation.values())), warm.mean_temperature_violation)
    assert warm.worst_plant_violation >= warm.mean_temperature_violation
    assert pick(scores) == 1
