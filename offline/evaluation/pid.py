"""PID baseline (the paper's LLM4PID analogue): ``plant.controllers.PIController``'s control law, vectorised
over envs, with its gains and fixed setpoints tuned by a grid search at ONE nominal spec and then used at
every spec.

Tuned: ``kp``, ``ki``, ``offset`` (target above the SLA setpoint), the fixed ``airflow`` and, for the plant
families (d, e), the fixed chilled-water setpoint and tower-fan speed. All candidates run the same seeded
episodes in one batched plant; the winner is the candidate with the lowest objective among those with
mean violation <= ``TUNE_TOL`` (temperature, C; humidity, %RH), else the lowest violation.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from offline.common.types import Spec
from offline.evaluation.base import Context, Method, cached, nominal_spec
from offline.evaluation.budgets import Budget
from offline.evaluation.protocol import simulate
from plant.controllers import GAINS, PIController, pi_law
from plant.core import DCManager
from plant.spec import FamilySpec

TUNE_TOL = {"temperature": 0.02, "humidity": 0.1}


def default_gains() -> dict[str, float]:
    """PIController's untuned defaults."""
    d = PIController.for_family("a")
    return {k: float(getattr(d, k)) for k in GAINS}


class VectorPI:
    """PIController's law for n envs at once; gains are scalars or per-env arrays (tuning batches)."""

    def __init__(self, fam: FamilySpec, gains: Mapping[str, Any]) -> None:
        self.fam = fam
        self.g = {k: np.asarray(gains.get(k, v), dtype=np.float64) for k, v in default_gains().items()}
        self.names = fam.action_names
        self.i_zone = fam.obs_names.index("zone_air_temperature")
        self.i_rh = (
            fam.obs_names.index("zone_relative_humidity")
            if "zone_relative_humidity" in fam.obs_names
            else None
        )
        self.integral = np.zeros(0)

    def reset(self, sim: DCManager) -> None:
        self.integral = np.zeros(sim.n)

    def set_spec(self, i: int, spec: Spec) -> None:
        pass  # the SLA setpoint is read from the plant each step

    def act(self, sim: DCManager, obs: np.ndarray) -> np.ndarray:
        rh = obs[:, self.i_rh] if self.i_rh is not None else None
        rh_target = sim.psi_arrays.get("humidity_setpoint", np.full(sim.n, 55.0))
        out, self.integral = pi_law(
            self.fam,
            obs[:, self.i_zone],
            sim.psi_arrays["temperature_setpoint"],
            self.integral,
            self.g,
            rh,
            rh_target,
        )
        return np.stack([out[k] for k in self.names], axis=1)


def candidates(fam: FamilySpec, ctx_budget: Budget) -> list[dict[str, float]]:
    b = ctx_budget
    axes: dict[str, Sequence[float]] = {
        "kp": b.pid_kp,
        "ki": b.pid_ki,
        "offset": b.pid_offset,
        "airflow": b.pid_airflow,
    }
    if "chilled_water_setpoint" in fam.action_names:
        axes["chilled_water_setpoint"] = b.pid_chw
        axes["tower_fan_speed"] = b.pid_tower
    out = [dict(zip(axes, combo, strict=True)) for combo in itertools.product(*axes.values())]
    return [{**default_gains(), **c} for c in out]


def score_gains(
    fam: FamilySpec,
    spec: Spec,
    gains: Sequence[Mapping[str, float]],
    seeds: Sequence[int],
    days: float,
    ew: float,
    ww: float,
) -> list[dict[str, float]]:
    """Mean violation/objective of each gain set at ``spec`` over ``seeds`` (one batched run)."""
    k = len(seeds)
    env_gains = {n: np.repeat([float(g[n]) for g in gains], k) for n in GAINS}
    env_specs = [spec] * (len(gains) * k)
    env_seeds = [int(s) for _ in gains for s in seeds]
    r = simulate(fam, env_specs, env_seeds, days, VectorPI(fam, env_gains))
    obj = r.objective(ew, ww)
    out = []
    for j in range(len(gains)):
        s = slice(j * k, (j + 1) * k)
        out.append(
            {
                "temperature_violation": float(r.temperature_violation[s].mean()),
                "humidity_violation": float(r.humidity_violation[s].mean()),
                "objective": float(obj[s].mean()),
            }
        )
    return out


def feasible(row: Mapping[str, float]) -> bool:
    return (
        row["temperature_violation"] <= TUNE_TOL["temperature"]
        and row["humidity_violation"] <= TUNE_TOL["humidity"]
    )


def pick(rows: Sequence[Mapping[str, float]]) -> int:
    ok = [i for i, r in enumerate(rows) if feasible(r)]
    if ok:
        return min(ok, key=lambda i: rows[i]["objective"])
    return min(
        range(len(rows)), key=lambda i: rows[i]["temperature_violation"] + rows[i]["humidity_violation"]
    )


def tune(fam: FamilySpec, budget: Budget, ew: float, ww: float) -> dict[str, Any]:
    """Grid search at the nominal spec; returns the gains, the untuned defaults' score and the winner's."""
    spec = nominal_spec(fam)
    cands = candidates(fam, budget)
    rows = score_gains(
        fam, spec, [default_gains(), *cands], budget.pid_tune_seeds, budget.pid_tune_days, ew, ww
    )
    base, rows = rows[0], rows[1:]
    i = pick(rows)
    return {
        "gains": cands[i],
        "tuned_score": rows[i],
        "untuned_score": base,
        "n_candidates": len(cands),
        "nominal_spec": spec.as_dict(),
        "tune_seeds": list(budget.pid_tune_seeds),
        "tune_days": budget.pid_tune_days,
    }


def prepare(ctx: Context) -> Method:
    b = ctx.budget
    key = {"b": b.as_dict(), "ew": ctx.ew, "ww": ctx.ww, "v": 1}
    res = cached(ctx, "pid_tuning", key, lambda: tune(ctx.fam, b, ctx.ew, ctx.ww))
    gains = res["gains"]
    return Method(
        key="pid",
        label="PID (tuned PI)",
        make=lambda specs: VectorPI(ctx.fam, gains),
        info={k: v for k, v in res.items()},
    )
