"""Torch-free inference for serving: hypernetwork generation and the generated main policy.

Everything here is float32 numpy with weights pre-arranged once at load time, so a generation is a few
matrix-vector products and an action is three small ``gemv`` calls.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from policy_artefact.architecture import MainPolicySpec

LOG_STD_MIN = -7.0
LOG_STD_MAX = 2.0


def normalise_spec(values: Any, low: Any, high: Any) -> Any:
    """Map physical mu/psi values to the hypernetwork input scale: ``low -> -1``, ``high -> +1``.

    Works on numpy arrays (returns float32) and on torch tensors (returns a tensor of the same dtype);
    values outside ``[low, high]`` (extrapolation) map outside [-1, 1] and are not clipped.
    """
    if hasattr(values, "new_tensor"):  # torch.Tensor, without importing torch here
        low = values.new_tensor(np.asarray(low, dtype=np.float64).tolist())
        high = values.new_tensor(np.asarray(high, dtype=np.float64).tolist())
        return 2.0 * (values - low) / (high - low) - 1.0
    v = np.asarray(values, dtype=np.float64)
    lo, hi = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    if np.any(hi <= lo):
        raise ValueError("normalise_spec: every high must exceed its low")
    return (2.0 * (v - lo) / (hi - lo) - 1.0).astype(np.float32)


def _f32(a: Any) -> np.ndarray:
    if hasattr(a, "detach"):  # torch tensor
        a = a.detach().cpu().numpy()
    return np.ascontiguousarray(np.asarray(a, dtype=np.float32))


class NumpyHyperNetwork:
    """numpy twin of :class:`offline.common.hypernet.HyperNetwork` (same tensor names)."""

    def __init__(
        self,
        mu_w: np.ndarray,
        mu_b: np.ndarray,
        psi_w: np.ndarray,
        psi_b: np.ndarray,
        trunk: list[tuple[np.ndarray, np.ndarray]],
        head_w: np.ndarray,
        head_b: np.ndarray,
    ) -> None:
        self.mu_w, self.mu_b, self.psi_w, self.psi_b = mu_w, mu_b, psi_w, psi_b
        self.trunk, self.head_w, self.head_b = trunk, head_w, head_b
        self.n_mu, self.n_psi = mu_w.shape[1], psi_w.shape[1]
        self.embed_dim = mu_w.shape[0]
        self.hidden = tuple(w.shape[0] for w, _ in trunk)
        self.n_params = head_w.shape[0]
        # shape consistency
        if psi_w.shape[0] != self.embed_dim or mu_b.shape != (self.embed_dim,) or psi_b.shape != mu_b.shape:
            raise ValueError("embedding layer shapes are inconsistent")
        fan_in = 2 * self.embed_dim
        for i, (w, b) in enumerate(trunk):
            if w.shape[1] != fan_in or b.shape != (w.shape[0],):
                raise ValueError(f"trunk.{i} has shape {w.shape}/{b.shape}, expected (*, {fan_in})")
            fan_in = w.shape[0]
        if head_w.shape[1] != fan_in or head_b.shape != (self.n_params,):
            raise ValueError(f"head has shape {head_w.shape}/{head_b.shape}, expected (*, {fan_in})")

    @classmethod
    def from_tensors(cls, tensors: Mapping[str, Any]) -> NumpyHyperNetwork:
        """Build from a ``HyperNetwork.state_dict()``-named mapping (numpy arrays or torch tensors)."""
        t = {k: _f32(v) for k, v in tensors.items()}
        try:
            trunk, i = [], 0
            while f"trunk.{i}.weight" in t:
                trunk.append((t[f"trunk.{i}.weight"], t[f"trunk.{i}.bias"]))
                i += 1
            return cls(
                t["mu_embed.weight"],
                t["mu_embed.bias"],
                t["psi_embed.weight"],
                t["psi_embed.bias"],
                trunk,
                t["head.weight"],
                t["head.bias"],
            )
        except KeyError as exc:
            raise ValueError(f"hypernetwork tensors are missing {exc.args[0]!r}") from None

    def generate(self, mu_n: np.ndarray, psi_n: np.ndarray) -> np.ndarray:
        """One spec (normalised mu (n_mu,), psi (n_psi,)) -> flat theta float32 (n_params,), a fresh array."""
        mu_n = np.asarray(mu_n, dtype=np.float32).reshape(self.n_mu)
        psi_n = np.asarray(psi_n, dtype=np.float32).reshape(self.n_psi)
        h = np.concatenate([self.mu_w @ mu_n, self.psi_w @ psi_n])
        h[: self.embed_dim] += self.mu_b
        h[self.embed_dim :] += self.psi_b
        np.tanh(h, out=h)
        for w, b in self.trunk:
            h = w @ h
            h += b
            np.tanh(h, out=h)
        theta = self.head_w @ h
        theta += self.head_b
        return theta

    def generate_batch(self, mu_n: np.ndarray, psi_n: np.ndarray) -> np.ndarray:
        """Many specs: mu_n (B, n_mu), psi_n (B, n_psi) -> theta (B, n_params)."""
        mu_n = np.asarray(mu_n, dtype=np.float32).reshape(-1, self.n_mu)
        psi_n = np.asarray(psi_n, dtype=np.float32).reshape(-1, self.n_psi)
        h = np.tanh(np.concatenate([mu_n @ self.mu_w.T + self.mu_b, psi_n @ self.psi_w.T + self.psi_b], 1))
        for w, b in self.trunk:
            h = np.tanh(h @ w.T + b)
        return h @ self.head_w.T + self.head_b


class MainPolicy:
    """A generated main policy: views into ``theta`` laid out by ``spec`` (no copies of the weights)."""

    def __init__(self, theta: np.ndarray, spec: MainPolicySpec) -> None:
        theta = np.ascontiguousarray(np.asarray(theta, dtype=np.float32).reshape(-1))
        if theta.shape[0] != spec.n_params:
            raise ValueError(f"theta has {theta.shape[0]} values, spec needs {spec.n_params}")
        theta.setflags(write=False)
        self.theta, self.spec = theta, spec
        p = {name: theta[a:b].reshape(shape) for name, a, b, shape in spec.param_slices()}
        self.layers = [(p[f"l{i}.weight"], p[f"l{i}.bias"]) for i in range(spec.n_hidden_layers)]
        self.mu_w, self.mu_b = p["mu.weight"], p["mu.bias"]
        self.log_std = np.clip(p["log_std"], LOG_STD_MIN, LOG_STD_MAX)
        self._relu = spec.activation == "relu"

    def mean(self, obs_n: np.ndarray) -> np.ndarray:
        """Normalised observation (obs_dim,) or (B, obs_dim) -> unsquashed mean action, float32."""
        x = np.asarray(obs_n, dtype=np.float32)
        if x.ndim == 1:
            for w, b in self.layers:
                x = w @ x
                x += b
                if self._relu:
                    np.maximum(x, 0.0, out=x)
                else:
                    np.tanh(x, out=x)
            y = self.mu_w @ x
            y += self.mu_b
            return y
        for w, b in self.layers:
            x = x @ w.T
            x += b
            x = np.maximum(x, 0.0) if self._relu else np.tanh(x, out=x)
        return x @ self.mu_w.T + self.mu_b
