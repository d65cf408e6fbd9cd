"""Model-based teacher (issue 11): MPC on each training plant's own model labels the trajectory pools.

PPO experts at this repository's budgets held the zone 0.1-0.8 C under the band edge and spent 4-7 %
more HVAC energy than the tuned PI and the MPC reference (docs/evaluation.md). With ``teacher.kind: mpc``
the build skips the experts: the pool's labels are the actions of the receding-horizon MPC of
``offline.evaluation.mpc`` planning on the exact plant it runs on (each training variant its own), with
a margin inside the band. Rollouts execute the teacher plus action noise (labels stay clean); DAgger
executes the distilled models and labels the states they visit with the teacher's action there. The
student sees only what a deployed policy sees (the plant's observations and the previous setpoints); the
teacher also sees the plant's state, model and forecasts, which is why it is a teacher and not a policy.

Measured at family a's nominal spec (1 spec, 16 teacher episodes + 8 DAgger, 2 days): the cloned 64x64
policy used 893 kWh where the MPC used 891 and the tuned PI 892, at zero violation (docs/offline.md,
"Training for transfer and energy").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from offline.common.config import TeacherConfig
from offline.common.policy import theta_policy
from offline.common.types import Spec
from offline.executors import Executor
from offline.stages.distill import DistilledModel
from offline.stages.evaluate import cpn_policy, hyper_thetas
from offline.stages.rollouts import Pool, episode_plan
from offline.stages.simulate import Policy, episode_rng
from plant.core import DCManager
from plant.group import plant_kwargs
from plant.spec import FamilySpec, get_family
from policy_artefact.architecture import MainPolicySpec


@dataclass(frozen=True)
class Student:
    """A distilled model as picklable data, run as a batch policy in a worker (DAgger)."""

    kind: str  # "hyper" (per-spec thetas) or "cpn"
    mspec: MainPolicySpec | None = None
    thetas: np.ndarray | None = None  # (n_specs, P), hyper
    state: dict[str, np.ndarray] | None = None  # cpn weights
    config: dict[str, Any] | None = None  # cpn config
    e_n: np.ndarray | None = None  # (n_specs, n_mu + n_psi) normalised specs, cpn
    dims: tuple[int, int, int, int] = (0, 0, 0, 0)  # n_mu, n_psi, obs_dim, act_dim (cpn)

    @classmethod
    def of(cls, fam: FamilySpec, r: DistilledModel, mspec: MainPolicySpec, e_n: np.ndarray) -> Student:
        """Distilled model ``r`` at the normalised specs ``e_n`` (a hypernetwork's thetas are generated here)."""
        n_mu, n_psi = len(fam.mu), len(fam.psi)
        if r.kind == "hyper":
            return cls("hyper", mspec=mspec, thetas=hyper_thetas(r.state, r.config, mspec, n_mu, n_psi, e_n))
        dims = (n_mu, n_psi, len(fam.observations), len(fam.actions))
        return cls("cpn", state=dict(r.state), config=dict(r.config), e_n=e_n, dims=dims)

    def policy(self, which: np.ndarray) -> Policy:
        if self.kind == "hyper":
            assert self.thetas is not None and self.mspec is not None
            return theta_policy(self.thetas, which, self.mspec)
        assert self.state is not None and self.config is not None and self.e_n is not None
        n_mu, n_psi, obs_dim, act_dim = self.dims
        return cpn_policy(self.state, self.config, n_mu, n_psi, obs_dim, act_dim, self.e_n[which])


@dataclass(frozen=True)
class TeacherTask:
    """One plant's episodes of a pool: env ``i`` runs ``specs[spec_index[i]]`` with episode seed
    ``seeds[i]`` and action noise ``noise[i]``, executed by the teacher or by ``student``."""

    family: str
    interface: FamilySpec  # the policy's observations (previous actions, plant context)
    plant: str
    specs: tuple[Spec, ...]
    spec_index: tuple[int, ...]
    seeds: tuple[int, ...]
    seed_index: tuple[int, ...]
    noise: tuple[float, ...]
    days: float
    initial_spread: tuple[float, float]
    teacher: TeacherConfig
    energy_weight: float
    water_weight: float
    noise_seed: int
    student: Student | None = None


def teacher_controller(task: TeacherTask) -> Any:
    from offline.evaluation.mpc import MPCController

    t = task.teacher
    return MPCController(
        get_family(task.family),
        horizon=t.horizon,
        block=t.block,
        replan=t.replan,
        samples=t.samples,
        iters=t.iters,
        elites=t.elites,
        ew=task.energy_weight,
        ww=task.water_weight,
        margin=t.margin,
        seed=task.noise_seed,
    )


def run_teacher(task: TeacherTask) -> dict[str, np.ndarray]:
    """Worker: roll out ``task``'s envs on its plant; returns the pool columns (env-major within a step)."""
    base = get_family(task.family)
    fam = task.interface
    specs = [task.specs[i] for i in task.spec_index]
    sim = DCManager(
        fam,
        [s.mu_dict for s in specs],
        [s.psi_dict for s in specs],
        days=task.days,
        initial_spread=task.initial_spread,
        **plant_kwargs(task.plant, base.name),
    )
    for i, sd in enumerate(task.seeds):
        sim.reset_one(i, episode_rng(sd))
    mpc = teacher_controller(task)
    mpc.reset(sim)
    which = np.asarray(task.spec_index)
    student = task.student.policy(which) if task.student is not None else None
    rng = np.random.default_rng(task.noise_seed)
    sigma = np.asarray(task.noise, dtype=np.float64)
    obs_rec, act_rec, t_rec = [], [], []
    for t in range(sim.episode_steps):
        phys = sim.physical_obs()
        obs_n = fam.physical_to_obs(phys)
        label = np.clip(base.physical_to_action(mpc.act(sim, phys)), -1.0, 1.0).astype(np.float64)
        a = label if student is None else np.asarray(student(obs_n), dtype=np.float64)
        if sigma.any():
            a = np.clip(a + rng.normal(size=a.shape) * sigma[:, None], -1.0, 1.0)
        obs_rec.append(obs_n.astype(np.float32))
        act_rec.append(label.astype(np.float32))
        t_rec.append(np.full(sim.n, t, dtype=np.int32))
        sim.set_actions(base.action_to_physical(a))
        sim.step()
    T = sim.episode_steps
    return {
        "spec_index": np.tile(which, T).astype(np.int32),
        "obs": np.concatenate(obs_rec),
        "action": np.concatenate(act_rec),
        "seed": np.tile(np.asarray(task.seed_index), T).astype(np.int32),
        "noise_std": np.tile(sigma, T).astype(np.float32),
        "t": np.concatenate(t_rec),
    }


def teacher_pool(
    interface: FamilySpec,
    specs: Sequence[Spec],
    plants: Sequence[str],
    n_seeds: int,
    noises: Sequence[float],
    days: float,
    initial_spread: Sequence[float],
    teacher: TeacherConfig,
    weights: tuple[float, float],
    seed: int,
    executor: Executor,
    student: Student | None = None,
    desc: str = "teacher rollouts",
) -> Pool:
    """Every spec x seed x noise level once, the episodes cycled over ``plants`` as in
    ``offline.stages.rollouts.collect_pool``; one worker task per plant (the MPC batches its envs)."""
    by_plant: dict[str, list[tuple[int, int, float]]] = {}
    for si, k, nz, p in episode_plan(len(specs), n_seeds, noises, plants):
        by_plant.setdefault(p, []).append((si, k, nz))
    tasks = [
        TeacherTask(
            family=interface.name,
            interface=interface,
            plant=p,
            specs=tuple(specs),
            spec_index=tuple(si for si, _, _ in rows),
            seeds=tuple(seed + k for _, k, _ in rows),
            seed_index=tuple(k for _, k, _ in rows),
            noise=tuple(nz for _, _, nz in rows),
            days=float(days),
            initial_spread=(float(initial_spread[0]), float(initial_spread[1])),
            teacher=teacher,
            energy_weight=weights[0],
            water_weight=weights[1],
            noise_seed=seed + 17 * j + 1,
            student=student,
        )
        for j, (p, rows) in enumerate(by_plant.items())
    ]
    parts = executor.map(run_teacher, tasks, desc=desc)
    e = np.stack([s.vector() for s in specs]).astype(np.float32)
    cols = {
        k: np.concatenate([p[k] for p in parts])
        for k in ("spec_index", "obs", "action", "seed", "noise_std", "t")
    }
    return Pool(e=e[cols["spec_index"]], **cols)
