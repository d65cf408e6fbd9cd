"""Stage 5: distillation of the trajectory pool into the hypernetwork ``H(e) -> theta`` (and the CPN).

Both minimise the Gaussian negative log-likelihood of the pool's (clean expert) actions. Validation uses a
separate pool from experts trained at interior specs that are not on the grid; training stops early when
the validation NLL has not improved for ``distill.patience`` epochs and the best-validation weights are
kept. Curves go to CSV and PNG.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from offline.common.config import DistillConfig
from offline.stages.rollouts import Pool
from plant.spec import FamilySpec
from policy_artefact.architecture import MainPolicySpec
from policy_artefact.numpy_runtime import normalise_spec

if TYPE_CHECKING:
    import torch


def spec_bounds(fam: FamilySpec) -> tuple[np.ndarray, np.ndarray]:
    """Physical bounds of the spec vector e = (mu, psi), the order the models normalise it in."""
    vars_ = (*fam.mu, *fam.psi)
    return np.array([v.low for v in vars_]), np.array([v.high for v in vars_])


@dataclass(frozen=True)
class DistillData:
    """The family-level inputs of every distillation run: pools, spec bounds, sizes and settings."""

    pool: Pool
    val_pool: Pool
    low: np.ndarray
    high: np.ndarray
    n_mu: int
    n_psi: int
    obs_dim: int
    act_dim: int
    distill: DistillConfig

    @classmethod
    def of(cls, fam: FamilySpec, pool: Pool, val_pool: Pool, distill: DistillConfig) -> DistillData:
        low, high = spec_bounds(fam)
        return cls(
            pool,
            val_pool,
            low,
            high,
            len(fam.mu),
            len(fam.psi),
            len(fam.observations),
            len(fam.actions),
            distill,
        )


@dataclass(frozen=True)
class DistillTask:
    """One model to train (a worker item): ``kind`` "hyper" or "cpn" with its seed; a DAgger refit also
    carries the grown pool, the warm-start weights and its epoch budget."""

    data: DistillData
    kind: Literal["hyper", "cpn"]
    seed: int
    pool: Pool | None = None  # default: data.pool
    init_state: Mapping[str, np.ndarray] | None = None
    epochs: int | None = None  # default: distill.epochs
    epoch0: int = 0
    round: int = 0
    lr_scale: float = 1.0
    threads: int = 1


@dataclass
class DistilledModel:
    """A trained model's best-validation weights (numpy), its architecture config, curves and costs."""

    kind: Literal["hyper", "cpn"]
    seed: int
    state: dict[str, np.ndarray]
    config: dict[str, Any]
    curves: list[dict[str, float]]
    best_epoch: int
    best_val_nll: float
    epochs_run: int
    n_train: int
    train_s: float
    pre_dagger_best_val_nll: float | None = None


@dataclass(frozen=True)
class Distilled:
    """Every distillation seed's hypernetwork and CPN; the first of each ships in the artefact."""

    hyper: list[DistilledModel]
    cpn: list[DistilledModel]

    @property
    def models(self) -> list[DistilledModel]:
        return [*self.hyper, *self.cpn]


def dense_forward(
    theta: torch.Tensor, obs: torch.Tensor, mspec: MainPolicySpec
) -> tuple[torch.Tensor, torch.Tensor]:
    """Main-policy forward of ONE flat theta (P,) on rows ``obs`` (B, obs_dim) with dense layers; the same
    layout and maths as ``offline.common.hypernet.main_policy_forward`` (a test checks they agree)."""
    import torch
    import torch.nn.functional as nnf

    from offline.common.hypernet import LOG_STD_MAX, LOG_STD_MIN

    p = {name: theta[a:b].reshape(shape) for name, a, b, shape in mspec.param_slices()}
    act = torch.tanh if mspec.activation == "tanh" else torch.relu
    h = obs
    for i in range(mspec.n_hidden_layers):
        h = act(nnf.linear(h, p[f"l{i}.weight"], p[f"l{i}.bias"]))
    mean = nnf.linear(h, p["mu.weight"], p["mu.bias"])
    log_std = p["log_std"].clamp(LOG_STD_MIN, LOG_STD_MAX).expand_as(mean)
    return mean, log_std


def _tensors(
    pool: Pool, low: np.ndarray, high: np.ndarray, n_mu: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    import torch

    e_n = normalise_spec(np.asarray(pool.e, dtype=np.float64), low, high)
    return (
        torch.from_numpy(e_n[:, :n_mu].copy()),
        torch.from_numpy(e_n[:, n_mu:].copy()),
        torch.from_numpy(np.asarray(pool.obs, dtype=np.float32)),
        torch.from_numpy(np.asarray(pool.action, dtype=np.float32)),
    )


def train_model(task: DistillTask) -> DistilledModel:
    """Train one model (``task.kind`` = "hyper" or "cpn") on its pool, validating on the data's
    validation pool. Returns the best-validation state dict (numpy), the curves and timings."""
    import torch

    from offline.common.hypernet import (
        ConditionalPolicyNetwork,
        HyperNetwork,
        gaussian_nll,
    )

    data = task.data
    torch.set_num_threads(task.threads)
    dc = data.distill
    seed = task.seed
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    low, high = data.low, data.high
    n_mu, n_psi = data.n_mu, data.n_psi
    obs_dim, act_dim = data.obs_dim, data.act_dim
    mspec = MainPolicySpec(obs_dim, act_dim, tuple(dc.main_hidden))
    tr = _tensors(task.pool if task.pool is not None else data.pool, low, high, n_mu)
    va = _tensors(data.val_pool, low, high, n_mu)
    model: HyperNetwork | ConditionalPolicyNetwork
    nll: Callable[[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]]
    if task.kind == "hyper":
        hyper = model = HyperNetwork(
            n_mu, n_psi, mspec, embed_dim=dc.embed_dim, hidden=tuple(dc.hyper_hidden)
        )

        def nll_hyper(
            mu_n: torch.Tensor, psi_n: torch.Tensor, obs: torch.Tensor, act: torch.Tensor
        ) -> tuple[torch.Tensor, torch.Tensor]:
            # one theta per distinct spec in the batch; each spec's rows then go through ordinary dense
            # layers (much cheaper than a per-row batched matmul over (B, n_params) weights)
            e = torch.cat([mu_n, psi_n], 1)
            uniq, inv = torch.unique(e, dim=0, return_inverse=True)
            theta = hyper(uniq[:, :n_mu], uniq[:, n_mu:])
            order = torch.argsort(inv)
            counts = torch.bincount(inv, minlength=uniq.shape[0]).tolist()
            obs_s, act_s = obs[order], act[order]
            means, stds, o = [], [], 0
            for g, c in enumerate(counts):
                if c == 0:
                    continue
                m, ls = dense_forward(theta[g], obs_s[o : o + c], mspec)
                means.append(m)
                stds.append(ls)
                o += c
            mean, log_std = torch.cat(means), torch.cat(stds)
            loss = gaussian_nll(mean, log_std, act_s)
            out_mean = torch.empty_like(mean)
            out_mean[order] = mean
            return loss, out_mean

        nll = nll_hyper
    else:
        cpn = model = ConditionalPolicyNetwork(n_mu, n_psi, obs_dim, act_dim, hidden=tuple(dc.cpn_hidden))

        def nll_cpn(
            mu_n: torch.Tensor, psi_n: torch.Tensor, obs: torch.Tensor, act: torch.Tensor
        ) -> tuple[torch.Tensor, torch.Tensor]:
            mean, log_std = cpn(mu_n, psi_n, obs)
            return gaussian_nll(mean, log_std, act), mean

        nll = nll_cpn

    if task.init_state is not None:  # DAgger refit: warm start from the previous round
        model.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in task.init_state.items()})
    lr = float(dc.lr) * float(task.lr_scale)
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=float(dc.weight_decay))
    epochs = task.epochs if task.epochs is not None else dc.epochs
    bs, patience = dc.batch_size, dc.patience
    epoch0, rnd = task.epoch0, task.round
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, epochs), eta_min=lr * 0.05)
    n = tr[0].shape[0]
    curves: list[dict[str, float]] = []
    best, best_epoch, bad = float("inf"), -1, 0
    best_state: dict[str, torch.Tensor] | None = None
    t0 = time.perf_counter()
    for ep in range(epochs):
        model.train()
        perm = torch.from_numpy(rng.permutation(n))
        tot, cnt = 0.0, 0
        for b in range(0, n, bs):
            ix = perm[b : b + bs]
            loss, _ = nll(tr[0][ix], tr[1][ix], tr[2][ix], tr[3][ix])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
            opt.step()
            tot += loss.item() * len(ix)
            cnt += len(ix)
        sched.step()
        model.eval()
        with torch.no_grad():
            vl, vmean = nll(*va)
            vmae = float((vmean.clamp(-1, 1) - va[3]).abs().mean())
        curves.append(
            {
                "epoch": epoch0 + ep,
                "round": rnd,
                "train_nll": tot / cnt,
                "val_nll": float(vl),
                "val_action_mae": vmae,
            }
        )
        if float(vl) < best - 1e-4:
            best, best_epoch, bad = float(vl), epoch0 + ep, 0
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        else:
            bad += 1
            if bad >= patience:
                break
    assert best_state is not None
    return DistilledModel(
        kind=task.kind,
        seed=seed,
        state={k: v.numpy() for k, v in best_state.items()},
        config=model.config(),
        curves=curves,
        best_epoch=best_epoch,
        best_val_nll=best,
        epochs_run=epoch0 + len(curves),
        n_train=int(n),
        train_s=time.perf_counter() - t0,
    )


def write_curves(results: Sequence[DistilledModel], folder: str | Path) -> list[str]:
    """``curves_<kind>.csv`` (all seeds) and ``curves.png``; returns the file names written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    names = []
    for kind in sorted({r.kind for r in results}):
        fname = f"curves_{kind}.csv"
        with open(folder / fname, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["seed", "round", "epoch", "train_nll", "val_nll", "val_action_mae"])
            for r in results:
                if r.kind != kind:
                    continue
                for c in r.curves:
                    w.writerow(
                        [
                            r.seed,
                            c.get("round", 0),
                            c["epoch"],
                            f"{c['train_nll']:.5f}",
                            f"{c['val_nll']:.5f}",
                            f"{c['val_action_mae']:.5f}",
                        ]
                    )
        names.append(fname)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for r in results:
        ep = [c["epoch"] for c in r.curves]
        style = "-" if r.kind == "hyper" else "--"
        lab = f"{'HyperNet' if r.kind == 'hyper' else 'CPN'} seed {r.seed}"
        axes[0].plot(ep, [c["train_nll"] for c in r.curves], style, label=f"{lab} train", alpha=0.6)
        axes[0].plot(ep, [c["val_nll"] for c in r.curves], style, label=f"{lab} val")
        axes[1].plot(ep, [c["val_action_mae"] for c in r.curves], style, label=lab)
    axes[0].set_xlabel("epoch")
    axes[0].set_ylabel("NLL")
    axes[0].set_title("NLL (validation: held-out interior specs)")
    lo = min(min(c["train_nll"] for c in r.curves) for r in results)
    axes[0].set_ylim(lo - 0.5, max(lo + 8.0, 5.0))  # an overfitting log_std makes val NLL explode
    axes[1].set_xlabel("epoch")
    axes[1].set_ylabel("|a - a_expert| (normalised)")
    axes[1].set_title("validation action MAE")
    axes[0].legend(fontsize=6)
    axes[1].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(folder / "curves.png", dpi=90)
    plt.close(fig)
    names.append("curves.png")
    return names
