"""DAgger refits of the distilled models (issue 3's feasibility study: state coverage is what makes a
distilled policy generalise).

Each round rolls out every distilled model at the training specs (its own actions executed, plus action
noise), labels the visited states with the expert's clean action, adds them to the model's pool and
refits the model from its current weights with early stopping on the same validation pool. The
hypernetwork and the CPN get the same treatment, so the comparison between them stays fair.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from offline.common.config import RolloutsConfig, TeacherConfig
from offline.common.timing import Timer
from offline.common.types import Log, Spec
from offline.executors import Executor
from offline.stages import distill as distill_stage
from offline.stages.distill import DistillData, DistilledModel, DistillTask
from offline.stages.rollouts import Pool, collect_pool
from offline.stages.teacher import Student, teacher_pool
from plant.spec import FamilySpec
from policy_artefact.architecture import MainPolicySpec
from policy_artefact.numpy_runtime import normalise_spec


def _teacher_round(
    fam: FamilySpec,
    inputs: DaggerInputs,
    r: DistilledModel,
    e_n: np.ndarray,
    seed: int,
    executor: Executor,
    noises: Sequence[float],
) -> Pool:
    """The states ``r`` visits on the training plants, labelled by the MPC teacher."""
    assert inputs.teacher is not None
    return teacher_pool(
        fam,
        inputs.specs,
        inputs.plants,
        inputs.teacher.dagger_seeds,
        noises,
        float(inputs.rollouts.days),
        inputs.initial_spread if inputs.initial_spread is not None else (-0.5, 0.5),
        inputs.teacher,
        inputs.weights,
        seed,
        executor,
        student=Student.of(fam, r, inputs.mspec, e_n),
        desc=f"DAgger teacher rollouts ({r.kind} {r.seed})",
    )


@dataclass(frozen=True)
class DaggerInputs:
    """What DAgger rolls out and labels: the training specs with their experts' thetas, and the data
    (pool, spec bounds, settings) the models were distilled from."""

    specs: Sequence[Spec]
    thetas: np.ndarray
    mspec: MainPolicySpec
    data: DistillData
    rollouts: RolloutsConfig
    seed: int
    plants: Sequence[str] = ("nominal",)  # the build's env.plants (DAgger visits the same plants)
    initial_spread: Sequence[float] | None = None  # the build's env.initial_spread
    teacher: TeacherConfig | None = None  # the MPC teacher labels DAgger states (teacher.kind mpc)
    weights: tuple[float, float] = (1.0, 0.0)  # objective weights the teacher plans with


def dagger_round(
    fam: FamilySpec,
    inputs: DaggerInputs,
    models: Sequence[DistilledModel],
    pools: Sequence[Pool],
    rnd: int,
    executor: Executor | None = None,
) -> tuple[list[Pool], list[DistillTask]]:
    """Roll out ``models`` (one DAgger round); returns the grown pools and the refit tasks."""
    dc = inputs.data.distill
    e_n = normalise_spec(np.stack([s.vector() for s in inputs.specs]), inputs.data.low, inputs.data.high)
    new_pools, tasks = [], []
    for j, (r, pool) in enumerate(zip(models, pools, strict=True)):
        if inputs.teacher is not None:
            assert executor is not None
            extra = _teacher_round(
                fam, inputs, r, e_n, inputs.seed + 1000 * rnd + j, executor, dc.dagger_noise
            )
        else:
            extra = collect_pool(
                fam,
                inputs.specs,
                inputs.thetas,
                inputs.mspec,
                inputs.rollouts,
                seed=inputs.seed + 1000 * rnd + j,
                executing=Student.of(fam, r, inputs.mspec, e_n).policy,
                noises=dc.dagger_noise,
                plants=inputs.plants,
                initial_spread=inputs.initial_spread,
            )
        grown = pool.merged(extra)
        new_pools.append(grown)
        tasks.append(
            DistillTask(
                data=inputs.data,
                pool=grown,
                kind=r.kind,
                seed=r.seed,
                init_state=r.state,
                epochs=dc.dagger_epochs,
                epoch0=r.epochs_run,
                round=rnd,
                lr_scale=0.5,
            )
        )
    return new_pools, tasks


def merge_results(old: DistilledModel, new: DistilledModel) -> DistilledModel:
    """The refit's weights with the curves of both rounds."""
    return replace(
        new,
        curves=[*old.curves, *new.curves],
        train_s=old.train_s + new.train_s,
        pre_dagger_best_val_nll=(
            old.pre_dagger_best_val_nll if old.pre_dagger_best_val_nll is not None else old.best_val_nll
        ),
    )


def run_dagger(
    fam: FamilySpec,
    inputs: DaggerInputs,
    models: list[DistilledModel],
    executor: Executor,
    timer: Timer,
    log: Log = print,
) -> list[DistilledModel]:
    """``distill.dagger_rounds`` rounds of roll-out, relabel and refit of every model."""
    pools = [inputs.data.pool] * len(models)
    for rnd in range(1, inputs.data.distill.dagger_rounds + 1):
        with timer.stage("policy rollout"):
            pools, tasks = dagger_round(fam, inputs, models, pools, rnd, executor)
        refits: list[DistilledModel | None] = [None] * len(tasks)
        for kind, stage in (("hyper", "hypernetwork training"), ("cpn", "CPN training")):
            idx = [i for i, t in enumerate(tasks) if t.kind == kind]
            with timer.stage(stage):
                done = executor.map(
                    distill_stage.train_model, [tasks[i] for i in idx], f"DAgger {kind} {rnd}"
                )
            for i, r in zip(idx, done, strict=True):
                refits[i] = r
        models = [merge_results(o, n) for o, n in zip(models, refits, strict=True) if n is not None]
        log(f"[{fam.name}] DAgger round {rnd}: pools grown to {len(pools[0])} samples")
    return models
