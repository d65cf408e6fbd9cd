"""Policies as flat parameter vectors in the service's main-policy layout.

Experts are SB3 PPO ``MlpPolicy`` actors with the same architecture as the main policy (tanh MLP, linear
mean head, state-independent log_std), so an expert is stored and run as a flat ``theta`` exactly like a
generated policy. :func:`batched_mean` runs many different thetas on their own observation rows at once,
which is how rollouts of all specs step through one vectorised plant.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from plant.spec import FamilySpec
from policy_artefact.architecture import MainPolicySpec


def main_policy_spec(family: FamilySpec, hidden: Sequence[int]) -> MainPolicySpec:
    """The family's main-policy architecture (its observation and action sizes, ``hidden`` layers)."""
    return MainPolicySpec(len(family.observations), len(family.actions), tuple(int(h) for h in hidden))


def sb3_actor_theta(model: Any, spec: MainPolicySpec) -> np.ndarray:
    """Flat theta (float32) of an SB3 PPO ``MlpPolicy`` actor in ``spec``'s layout."""
    pol = model.policy
    linears = [m for m in pol.mlp_extractor.policy_net if hasattr(m, "weight")]
    if len(linears) != spec.n_hidden_layers:
        raise ValueError(f"SB3 actor has {len(linears)} hidden layers, spec has {spec.n_hidden_layers}")
    parts: dict[str, np.ndarray] = {}
    for i, lin in enumerate(linears):
        parts[f"l{i}.weight"] = lin.weight.detach().cpu().numpy()
        parts[f"l{i}.bias"] = lin.bias.detach().cpu().numpy()
    parts["mu.weight"] = pol.action_net.weight.detach().cpu().numpy()
    parts["mu.bias"] = pol.action_net.bias.detach().cpu().numpy()
    parts["log_std"] = pol.log_std.detach().cpu().numpy()
    flat = []
    for name, shape in spec.param_layout():
        a = parts[name]
        if tuple(a.shape) != tuple(shape):
            raise ValueError(f"SB3 actor {name} has shape {a.shape}, spec expects {shape}")
        flat.append(a.reshape(-1))
    return np.concatenate(flat).astype(np.float32)


def unpack(thetas: np.ndarray, spec: MainPolicySpec) -> dict[str, np.ndarray]:
    """(K, P) thetas -> name -> (K, *shape)."""
    thetas = np.asarray(thetas, dtype=np.float32).reshape(-1, spec.n_params)
    return {n: thetas[:, a:b].reshape(-1, *shape) for n, a, b, shape in spec.param_slices()}


def batched_mean(
    thetas: np.ndarray, which: np.ndarray, obs_n: np.ndarray, spec: MainPolicySpec
) -> np.ndarray:
    """Mean actions for rows ``obs_n`` (B, obs_dim), row ``b`` using policy ``thetas[which[b]]``."""
    p = unpack(thetas, spec)
    x = np.asarray(obs_n, dtype=np.float32)
    act = np.tanh if spec.activation == "tanh" else (lambda z: np.maximum(z, 0.0))
    for i in range(spec.n_hidden_layers):
        W, b = p[f"l{i}.weight"][which], p[f"l{i}.bias"][which]
        x = act(np.einsum("bij,bj->bi", W, x) + b)
    return np.einsum("bij,bj->bi", p["mu.weight"][which], x) + p["mu.bias"][which]


def theta_policy(
    thetas: np.ndarray, which: np.ndarray, spec: MainPolicySpec
) -> Callable[[np.ndarray], np.ndarray]:
    """A ``obs_n (n_envs, obs_dim) -> clipped normalised action`` callable for a vec env whose env ``i``
    runs policy ``thetas[which[i]]``."""
    thetas = np.asarray(thetas, dtype=np.float32)
    which = np.asarray(which)

    def f(obs_n: np.ndarray) -> np.ndarray:
        return np.clip(batched_mean(thetas, which, obs_n, spec), -1.0, 1.0)

    return f
