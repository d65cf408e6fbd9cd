"""Shared pieces of the evaluation methods: the per-family context, the method record, a small on-disk cache
and the batched controllers that run flat main-policy parameters (experts, generated policies) or the CPN."""

from __future__ import annotations

import hashlib
import json
import pickle
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from offline.common.config import BuildConfig
from offline.common.policy import batched_mean, main_policy_spec
from offline.common.types import Spec
from offline.evaluation.budgets import Budget
from offline.stages.train import PPOTask
from plant.core import DCManager
from plant.spec import FamilySpec
from policy_artefact.architecture import MainPolicySpec
from policy_artefact.numpy_runtime import normalise_spec


@dataclass
class Context:
    """Everything a method needs for one family."""

    fam: FamilySpec
    budget: Budget
    cfg: BuildConfig  # offline build configuration (the artefact's resolved config when present)
    specs: list[Spec]  # held-out specs
    cache: Path
    artefact: Any = None  # policy_artefact.Artefact or None
    reward_source: str = ""  # the artefact's selected reward form (experts of the DRL baselines use it)
    log: Callable[[str], None] = print
    methods: dict[str, Method] = field(default_factory=dict)  # prepared methods (ablation reuses them)

    @property
    def ew(self) -> float:
        return self.cfg.objective.energy_weight

    @property
    def ww(self) -> float:
        return self.cfg.objective.water_weight

    def mspec(self) -> MainPolicySpec:
        return main_policy_spec(self.fam, self.cfg.distill.main_hidden)


@dataclass
class Method:
    """A prepared method: ``make(env_specs)`` returns a controller for a batch of envs."""

    key: str
    label: str
    make: Callable[[list[Spec]], Any]
    info: dict[str, Any] = field(default_factory=dict)
    specs: list[Spec] | None = None  # evaluate only on these held-out specs (oracle, MPC)
    deployable: bool = True  # False for the model-based optimum (a reference, never bolded)
    zero_shot: bool = True  # False where a new spec needs training (oracle)


def cached(ctx: Context, name: str, key: Mapping[str, Any], fn: Callable[[], Any]) -> Any:
    """``fn()`` memoised on disk under ``ctx.cache`` by ``name`` and a hash of ``key``."""
    h = hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:12]
    path = ctx.cache / f"{name}-{h}.pkl"
    if path.exists():
        with open(path, "rb") as f:
            return pickle.load(f)
    t0 = time.perf_counter()
    out = fn()
    ctx.log(f"  [{ctx.fam.name}] {name}: {time.perf_counter() - t0:.0f} s")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    with open(tmp, "wb") as f:
        pickle.dump(out, f)
    tmp.replace(path)
    return out


def ppo_task(ctx: Context, spec: Spec, source: str, steps: int, seed: int, tag: Any = 0) -> PPOTask:
    """A task for :func:`offline.stages.train.train_ppo` with the build's PPO settings."""
    if not source:
        raise RuntimeError(f"family {ctx.fam.name}: the build has not selected its reward form yet")
    return PPOTask.of(ctx.cfg, ctx.fam.name, spec, source, steps, seed, tag)


class ThetaController:
    """Env ``i`` runs the main policy ``thetas_for([spec_i])`` (experts, generated policies)."""

    def __init__(
        self,
        fam: FamilySpec,
        mspec: MainPolicySpec,
        specs: Sequence[Spec],
        thetas_for: Callable[[Sequence[Spec]], np.ndarray],
    ) -> None:
        self.fam, self.mspec, self.specs, self.thetas_for = fam, mspec, list(specs), thetas_for
        self.thetas = np.zeros((0, mspec.n_params), dtype=np.float32)

    def reset(self, sim: DCManager) -> None:
        self.thetas = np.asarray(self.thetas_for(self.specs), dtype=np.float32).copy()

    def set_spec(self, i: int, spec: Spec) -> None:
        self.specs[i] = spec
        self.thetas[i] = np.asarray(self.thetas_for([spec]), dtype=np.float32)[0]

    def act(self, sim: DCManager, obs: np.ndarray) -> np.ndarray:
        obs_n = self.fam.physical_to_obs(obs)
        a = batched_mean(self.thetas, np.arange(len(self.thetas)), obs_n, self.mspec)
        return self.fam.action_to_physical(np.clip(a, -1.0, 1.0))


class CPNController:
    """The artefact's conditional policy network ``pi(a | s, e)`` in numpy (tanh MLP, linear mean)."""

    def __init__(
        self,
        fam: FamilySpec,
        tensors: Mapping[str, np.ndarray],
        low: np.ndarray,
        high: np.ndarray,
        specs: Sequence[Spec],
    ) -> None:
        self.fam, self.low, self.high = fam, np.asarray(low), np.asarray(high)
        n = sum(1 for k in tensors if k.startswith("trunk.") and k.endswith(".weight"))
        self.layers = [(tensors[f"trunk.{i}.weight"], tensors[f"trunk.{i}.bias"]) for i in range(n)]
        self.head = (tensors["mu.weight"], tensors["mu.bias"])
        self.specs = list(specs)
        self.e_n = np.zeros((0, len(low)), dtype=np.float32)

    def _e(self, specs: Sequence[Spec]) -> np.ndarray:
        return normalise_spec(np.stack([s.vector() for s in specs]), self.low, self.high)

    def reset(self, sim: DCManager) -> None:
        self.e_n = self._e(self.specs)

    def set_spec(self, i: int, spec: Spec) -> None:
        self.specs[i] = spec
        self.e_n[i] = self._e([spec])[0]

    def act(self, sim: DCManager, obs: np.ndarray) -> np.ndarray:
        h = np.concatenate([self.e_n, self.fam.physical_to_obs(obs)], axis=1).astype(np.float32)
        for w, b in self.layers:
            h = np.tanh(h @ w.T + b)
        a = h @ self.head[0].T + self.head[1]
        return self.fam.action_to_physical(np.clip(a, -1.0, 1.0))


class ConstantController:
    """The same physical action in every env."""

    def __init__(self, action: np.ndarray) -> None:
        self.action = np.asarray(action, dtype=np.float64)

    def reset(self, sim: DCManager) -> None:
        self.n = sim.n

    def set_spec(self, i: int, spec: Spec) -> None:
        pass

    def act(self, sim: DCManager, obs: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.action, (sim.n, self.action.shape[-1]))


def nominal_spec(fam: FamilySpec) -> Spec:
    """The envelope centre (a 5 x 5 grid point): where PID is tuned and the fixed DRL agent is trained."""
    mid = {v.name: 0.5 * (v.low + v.high) for v in fam.mu}
    return Spec.make(mid, {v.name: 0.5 * (v.low + v.high) for v in fam.psi})
