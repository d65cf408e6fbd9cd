"""Torch modules for training: the hypernetwork ``H(mu, psi) -> theta``, the functional main-policy forward,
the Gaussian NLL used for distillation, and the conditional policy network (CPN) baseline.

Tensor names of :class:`HyperNetwork` ``state_dict()`` are the artefact's ``hypernet.safetensors`` keys
(see FORMAT.md); :mod:`policy_artefact.numpy_runtime` reads the same names.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
from torch import nn

from policy_artefact.architecture import MainPolicySpec
from policy_artefact.numpy_runtime import LOG_STD_MAX, LOG_STD_MIN, normalise_spec

__all__ = [
    "LOG_STD_MAX",
    "LOG_STD_MIN",
    "ConditionalPolicyNetwork",
    "HyperNetwork",
    "gaussian_nll",
    "init_main_policy_theta",
    "main_policy_forward",
    "normalise_spec",
]

_ACT = {"tanh": torch.tanh, "relu": torch.relu}


def init_main_policy_theta(spec: MainPolicySpec, generator: torch.Generator | None = None) -> torch.Tensor:
    """A standard-initialised main policy as a flat theta (P,): orthogonal weights (gain sqrt(2) for hidden
    layers, 0.01 for the mean head, as stable-baselines3 does), zero biases, log_std = 0."""
    parts: list[torch.Tensor] = []
    for name, shape in spec.param_layout():
        if name.endswith(".weight"):
            gain = 0.01 if name.startswith("mu.") else math.sqrt(2.0)
            w = torch.empty(shape)
            if generator is None:
                nn.init.orthogonal_(w, gain=gain)
            else:
                nn.init.orthogonal_(w, gain=gain, generator=generator)
            parts.append(w.reshape(-1))
        else:  # biases and log_std
            parts.append(torch.zeros(shape).reshape(-1))
    return torch.cat(parts)


class HyperNetwork(nn.Module):
    """``H(mu_n, psi_n) -> theta (B, n_params)``.

    mu and psi (already normalised to [-1, 1] over the trained envelope, see :func:`normalise_spec`) go
    through separate embedding layers (Linear + tanh), are concatenated, pass an MLP (tanh) and a final
    Linear that emits every weight and bias of the main policy. The output layer starts with small weights
    and a bias equal to a standard-initialised main policy, so training starts from a sane policy.
    """

    def __init__(
        self,
        n_mu: int,
        n_psi: int,
        spec: MainPolicySpec,
        embed_dim: int = 32,
        hidden: Sequence[int] = (256, 256),
    ) -> None:
        super().__init__()
        self.n_mu, self.n_psi, self.spec = int(n_mu), int(n_psi), spec
        self.embed_dim, self.hidden = int(embed_dim), tuple(int(h) for h in hidden)
        if self.n_mu < 1 or self.n_psi < 1:
            raise ValueError("n_mu and n_psi must be >= 1")
        self.mu_embed = nn.Linear(self.n_mu, self.embed_dim)
        self.psi_embed = nn.Linear(self.n_psi, self.embed_dim)
        sizes = [2 * self.embed_dim, *self.hidden]
        self.trunk = nn.ModuleList(nn.Linear(a, b) for a, b in itertools.pairwise(sizes))
        self.head = nn.Linear(sizes[-1], spec.n_params)
        with torch.no_grad():
            nn.init.uniform_(self.head.weight, -1e-3, 1e-3)
            self.head.bias.copy_(init_main_policy_theta(spec))

    def config(self) -> dict:
        """The ``hypernetwork`` section of an artefact manifest."""
        return {"embed_dim": self.embed_dim, "hidden": list(self.hidden)}

    def forward(self, mu_n: torch.Tensor, psi_n: torch.Tensor) -> torch.Tensor:
        if mu_n.dim() == 1:
            mu_n = mu_n.unsqueeze(0)
        if psi_n.dim() == 1:
            psi_n = psi_n.unsqueeze(0)
        h = torch.cat([torch.tanh(self.mu_embed(mu_n)), torch.tanh(self.psi_embed(psi_n))], dim=-1)
        for layer in self.trunk:
            h = torch.tanh(layer(h))
        return self.head(h)


def main_policy_forward(
    theta: torch.Tensor, obs: torch.Tensor, spec: MainPolicySpec
) -> tuple[torch.Tensor, torch.Tensor]:
    """Batched functional forward of the main policy.

    ``theta`` (B, P) or (P,) shared by all rows, ``obs`` (B, obs_dim) normalised -> ``mean`` (B, act_dim) in
    normalised action space (unsquashed; serving clips to [-1, 1]) and ``log_std`` (B, act_dim) clamped to
    [LOG_STD_MIN, LOG_STD_MAX]. Gradients flow to theta.
    """
    if theta.dim() == 1:
        theta = theta.unsqueeze(0).expand(obs.shape[0], -1)
    B = obs.shape[0]
    if theta.shape[0] != B:
        raise ValueError(f"theta batch {theta.shape[0]} != obs batch {B}")
    act = _ACT[spec.activation]
    params = {name: theta[:, a:b].reshape(B, *shape) for name, a, b, shape in spec.param_slices()}
    h = obs.unsqueeze(-1)  # (B, in, 1)
    for i in range(spec.n_hidden_layers):
        h = act(torch.bmm(params[f"l{i}.weight"], h) + params[f"l{i}.bias"].unsqueeze(-1))
    mean = (torch.bmm(params["mu.weight"], h) + params["mu.bias"].unsqueeze(-1)).squeeze(-1)
    log_std = params["log_std"].clamp(LOG_STD_MIN, LOG_STD_MAX)
    return mean, log_std


def gaussian_nll(mean: torch.Tensor, log_std: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """Mean negative log-likelihood of ``actions`` under a diagonal Gaussian (summed over action dims)."""
    z = (actions - mean) * torch.exp(-log_std)
    nll = 0.5 * z.pow(2) + log_std + 0.5 * math.log(2.0 * math.pi)
    return nll.sum(dim=-1).mean()


class ConditionalPolicyNetwork(nn.Module):
    """The paper's CPN baseline ``pi(a | s, e)``: one MLP on ``concat(mu_n, psi_n, obs_n)``.

    ``forward(mu_n, psi_n, obs_n) -> (mean, log_std)``, shapes as :func:`main_policy_forward`.
    """

    def __init__(
        self, n_mu: int, n_psi: int, obs_dim: int, act_dim: int, hidden: Sequence[int] = (256, 256)
    ) -> None:
        super().__init__()
        self.n_mu, self.n_psi, self.obs_dim, self.act_dim = int(n_mu), int(n_psi), int(obs_dim), int(act_dim)
        self.hidden = tuple(int(h) for h in hidden)
        sizes = [self.n_mu + self.n_psi + self.obs_dim, *self.hidden]
        self.trunk = nn.ModuleList(nn.Linear(a, b) for a, b in itertools.pairwise(sizes))
        self.mu = nn.Linear(sizes[-1], self.act_dim)
        self.log_std = nn.Parameter(torch.zeros(self.act_dim))
        with torch.no_grad():
            for layer in self.trunk:
                assert isinstance(layer, nn.Linear)
                nn.init.orthogonal_(layer.weight, gain=math.sqrt(2.0))
                layer.bias.zero_()
            nn.init.orthogonal_(self.mu.weight, gain=0.01)
            self.mu.bias.zero_()

    def config(self) -> dict:
        """The ``cpn`` section of an artefact manifest."""
        return {"hidden": list(self.hidden)}

    def forward(
        self, mu_n: torch.Tensor, psi_n: torch.Tensor, obs_n: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        B = obs_n.shape[0]
        if mu_n.dim() == 1:
            mu_n = mu_n.unsqueeze(0).expand(B, -1)
        if psi_n.dim() == 1:
            psi_n = psi_n.unsqueeze(0).expand(B, -1)
        h = torch.cat([mu_n, psi_n, obs_n], dim=-1)
        for layer in self.trunk:
            h = torch.tanh(layer(h))
        mean = self.mu(h)
        log_std = self.log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).expand_as(mean)
        return mean, log_std
