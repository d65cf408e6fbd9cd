"""Stage 4 (paper step 7): the trajectory pool ``(e, s, a)``.

All experts run at once in one vectorised plant: env ``i`` runs spec ``spec_index[i]`` with its own seed
and action-noise level, and the batched main-policy forward computes every env's expert action in one
einsum per step (cost grows sub-linearly in the number of specs). The executed action is
``clip(expert + N(0, sigma), -1, 1)``; the recorded label is always the expert's clean (deterministic)
action, so noisy rollouts widen state coverage without teaching the noise (issue 3's feasibility study).

Pool format (``pool.npz``, all float32 unless noted; N samples):

- ``e`` (N, n_mu + n_psi): spec in physical units, order ``mu_names + psi_names``
- ``spec_index`` (N,) int32: row into ``specs`` (the JSON list in ``pool_specs.json``)
- ``obs`` (N, obs_dim): the plant-normalised observation (== the artefact's normalisation)
- ``action`` (N, act_dim): the expert's clean action, normalised to [-1, 1]
- ``seed`` (N,) int32: workload/weather seed index; ``noise_std`` (N,): executed-action noise;
  ``t`` (N,) int32: control step within the episode
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from offline.common.config import RolloutsConfig
from offline.common.policy import theta_policy
from offline.common.types import Spec
from offline.stages.simulate import run_episodes
from plant.spec import FamilySpec
from policy_artefact.architecture import MainPolicySpec


@dataclass(frozen=True)
class Pool:
    """Trajectory samples (the module docstring describes each array); one row per (env, step)."""

    e: np.ndarray
    spec_index: np.ndarray
    obs: np.ndarray
    action: np.ndarray
    seed: np.ndarray
    noise_std: np.ndarray
    t: np.ndarray

    def __len__(self) -> int:
        return len(self.obs)

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays by name, in the ``pool.npz`` order."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray]) -> Pool:
        return cls(**{f.name: np.asarray(arrays[f.name]) for f in fields(cls)})

    def merged(self, *others: Pool) -> Pool:
        """This pool followed by ``others`` (e.g. expert rollouts + DAgger rollouts)."""
        pools = (self, *others)
        return Pool(**{f.name: np.concatenate([getattr(p, f.name) for p in pools]) for f in fields(self)})


def episode_plan(
    n_specs: int, n_seeds: int, noises: Sequence[float], plants: Sequence[str]
) -> list[tuple[int, int, float, str]]:
    """(spec index, seed index, noise level, plant) of every episode of a pool: each spec x seed x noise
    level once, the plants cycled so that every spec is seen on several of them (one definition for the
    expert rollouts and the MPC teacher's)."""
    out = []
    for si in range(n_specs):
        for k in range(n_seeds):
            for li, nz in enumerate(noises):
                out.append((si, k, float(nz), plants[(si + k * len(noises) + li) % len(plants)]))
    return out


def collect_pool(
    family: FamilySpec,
    specs: Sequence[Spec],
    thetas: np.ndarray,
    mspec: MainPolicySpec,
    rollouts: RolloutsConfig,
    seed: int,
    executing: Callable[[np.ndarray], Callable[[np.ndarray], np.ndarray]] | None = None,
    noises: Sequence[float] | None = None,
    plants: Sequence[str] = ("nominal",),
    initial_spread: Sequence[float] | None = None,
) -> Pool:
    """Roll out every spec x seed x noise level (``rollouts.noise_std`` unless ``noises``) at once; labels
    are the experts' clean actions.

    ``executing`` (DAgger): a factory ``env_spec_index (n_envs,) -> policy`` whose actions are executed
    instead of the experts' (the experts still label the visited states). ``plants`` are cycled over each
    spec's episodes (seed x noise level), so every spec is seen on several plants."""
    n_seeds = rollouts.seeds
    levels = [float(x) for x in (rollouts.noise_std if noises is None else noises)]
    plan = episode_plan(len(specs), n_seeds, levels, plants)
    env_spec = [si for si, _, _, _ in plan]
    env_seed = [k for _, k, _, _ in plan]
    env_noise = [nz for _, _, nz, _ in plan]
    env_plant = [p for _, _, _, p in plan]
    env_spec_a = np.array(env_spec)
    expert = theta_policy(thetas, env_spec_a, mspec)
    _, rec = run_episodes(
        family,
        [specs[i] for i in env_spec],
        expert if executing is None else executing(env_spec_a),
        seed=seed,
        days=float(rollouts.days),
        noise_std=np.array(env_noise),
        record=True,
        noise_seed=seed + 1,
        env_seeds=[seed + k for k in env_seed],
        label_policy=None if executing is None else expert,
        plants=env_plant,
        initial_spread=initial_spread,
    )
    assert rec is not None
    T, n = rec["obs"].shape[:2]
    e = np.stack([s.vector() for s in specs]).astype(np.float32)
    idx = np.tile(env_spec_a, T)
    return Pool(
        e=e[idx],
        spec_index=idx.astype(np.int32),
        obs=rec["obs"].reshape(T * n, -1),
        action=rec["action"].reshape(T * n, -1),
        seed=np.tile(np.array(env_seed), T).astype(np.int32),
        noise_std=np.tile(np.array(env_noise), T).astype(np.float32),
        t=np.repeat(np.arange(T), n).astype(np.int32),
    )


def save_pool(pool: Pool, specs: Sequence[Spec], folder: str | Path, name: str) -> Path:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.npz"
    np.savez_compressed(path, **pool.arrays())  # type: ignore[arg-type]
    (folder / f"{name}_specs.json").write_text(json.dumps([s.as_dict() for s in specs], indent=1))
    return path
