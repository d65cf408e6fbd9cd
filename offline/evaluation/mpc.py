"""Model-based optimum: receding-horizon optimisation (MPC) on the simulator itself.

Not deployable (it needs the true plant model and a perfect workload/weather forecast), it tells how much
objective a learned policy leaves on the table. Every ``block`` steps, for each env, a cross-entropy search
(CEM) over block-constant action sequences of ``horizon`` steps runs on copies of the env's exact plant
state (``DCManager.state``, ``minute``, ``step_idx``, ``schedule``, ``out`` and the env's mu/psi), scoring
``objective + penalty * violation`` where the violation is taken against the band shrunk by ``margin``.
The first block of the best sequence is applied for ``replan`` steps; the rest warm-starts the next search.
The first search starts from the best constant action over the horizon on a coarse grid. Measured on
family a/d at the nominal spec (1 day): one constant action per horizon (block = horizon = 4 h) re-planned
every hour beat the best constant action of the whole day by 3.8 % / 0.7 % at zero violation, where
4-block sequences with the same sample budget did not (CEM in 4x more dimensions).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from offline.common.types import Spec
from offline.evaluation.base import Context, Method
from plant.core import STEPS_PER_DAY, DCManager
from plant.spec import FamilySpec


class MPCController:
    def __init__(
        self,
        fam: FamilySpec,
        horizon: int = 16,
        block: int = 4,
        samples: int = 24,
        iters: int = 3,
        elites: int = 5,
        ew: float = 1.0,
        ww: float = 0.0,
        penalty: float = 200.0,
        margin: float = 0.02,
        std0: float = 0.25,
        seed: int = 0,
        replan: int | None = None,
    ) -> None:
        self.std0 = std0
        self.replan = int(replan or block)
        self.fam, self.H, self.B = fam, int(horizon), int(block)
        self.nb = max(1, -(-self.H // self.B))
        self.K, self.iters, self.elites = int(samples), int(iters), int(elites)
        self.ew, self.ww, self.penalty, self.margin = ew, ww, penalty, margin
        self.rng = np.random.default_rng(seed)
        self.A = len(fam.actions)

    def reset(self, sim: DCManager) -> None:
        n, K = sim.n, self.K
        extra_days = (self.H + 2) / STEPS_PER_DAY
        self.plan_sim = DCManager(
            self.fam,
            [m for m in sim.mu for _ in range(K)],
            [p for p in sim.psi for _ in range(K)],
            days=sim.days + extra_days,
            scene=sim.scene,  # plans on the plant it controls (a variant's, too)
        )
        self.mean = np.zeros((n, self.nb, self.A))
        self.t = 0
        self.current = np.zeros((n, self.A))
        self.scale: np.ndarray | None = None
        self.started = False

    def set_spec(self, i: int, spec: Spec) -> None:
        for k in range(self.K):
            self.plan_sim.set_mu(i * self.K + k, spec.mu_dict)
            self.plan_sim.set_psi(i * self.K + k, spec.psi_dict)

    def _load(self, sim: DCManager) -> None:
        ps, K = self.plan_sim, self.K
        ps.state[:] = np.repeat(sim.state, K, axis=0)
        ps.minute[:] = np.repeat(sim.minute, K)
        ps.step_idx[:] = np.repeat(sim.step_idx, K)
        ps.out[:] = np.repeat(sim.out, K, axis=0)
        w = sim.schedule.shape[1]
        ps.schedule[:, :w] = np.repeat(sim.schedule, K, axis=0)
        ps.schedule[:, w:] = ps.schedule[:, w - 1 : w]
        for i in range(sim.n):  # mid-episode spec changes (sim.set_mu/set_psi) are honoured
            if ps.mu[i * K] != sim.mu[i] or ps.psi[i * K] != sim.psi[i]:
                for k in range(K):
                    ps.set_mu(i * K + k, sim.mu[i])
                    ps.set_psi(i * K + k, sim.psi[i])

    def _rollout_cost(self, seqs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """seqs (n*K, nb, A) normalised -> (objective, violation) summed over the horizon."""
        ps, fs = self.plan_sim, self.fam
        obj = np.zeros(ps.n)
        viol = np.zeros(ps.n)
        band = fs.sla.get("temperature_band", 1.0) - self.margin
        hband = fs.sla.get("humidity_band", 5.0) - 5.0 * self.margin
        sp = ps.psi_arrays["temperature_setpoint"]
        for h in range(self.H):
            ps.set_actions(fs.action_to_physical(seqs[:, h // self.B]))
            m = ps.step()
            obj += self.ew * m["hvac_energy"] + self.ww * m["water"]
            viol += np.maximum(0.0, np.abs(m["zone_air_temperature"] - sp) - band)
            if "humidity_setpoint" in ps.psi_arrays:
                hs = ps.psi_arrays["humidity_setpoint"]
                viol += 0.2 * np.maximum(0.0, np.abs(m["zone_relative_humidity"] - hs) - hband)
        return obj, viol

    def _initial_guess(self, sim: DCManager) -> None:
        """Warm start of the first search: the best constant action over the horizon on a coarse grid."""
        from plant.baselines import default_grid

        grid = self.fam.physical_to_action(
            np.array([[g[k] for k in self.fam.action_names] for g in default_grid(self.fam, 2.0)])
        ).astype(np.float64)
        n, K = sim.n, self.K
        costs = np.full((n, len(grid)), np.inf)
        for j0 in range(0, len(grid), K):
            chunk = grid[j0 : j0 + K]
            seqs = np.repeat(chunk[None], n, axis=0)
            pad = np.repeat(seqs[:, -1:], K - len(chunk), axis=1)
            seqs = np.concatenate([seqs, pad], axis=1)
            self._load(sim)
            obj, viol = self._rollout_cost(np.repeat(seqs.reshape(n * K, 1, -1), self.nb, axis=1))
            if self.scale is None:
                self.scale = np.maximum(obj.reshape(n, K).mean(axis=1) / self.H, 1e-6)
            c = (obj + self.penalty * np.repeat(self.scale, K) * viol).reshape(n, K)
            costs[:, j0 : j0 + len(chunk)] = c[:, : len(chunk)]
        best = grid[np.argmin(costs, axis=1)]
        self.mean = np.repeat(best[:, None], self.nb, axis=1)

    def _plan(self, sim: DCManager) -> None:
        if not self.started:
            self._initial_guess(sim)
            self.started = True
        n, K, nb, A = sim.n, self.K, self.nb, self.A
        mean = self.mean.copy()
        std = np.full((n, nb, A), self.std0)
        best = mean.copy()
        best_cost = np.full(n, np.inf)
        for _ in range(self.iters):
            eps = self.rng.normal(size=(n, K, nb, A))
            seqs = np.clip(mean[:, None] + std[:, None] * eps, -1.0, 1.0)
            seqs[:, 0] = mean  # keep the warm start as a candidate
            self._load(sim)
            obj, viol = self._rollout_cost(seqs.reshape(n * K, nb, A))
            if self.scale is None:  # cost of one step of typical operation, per env
                self.scale = np.maximum(obj.reshape(n, K).mean(axis=1) / self.H, 1e-6)
            cost = (obj + self.penalty * np.repeat(self.scale, K) * viol).reshape(n, K)
            order = np.argsort(cost, axis=1)
            el = np.take_along_axis(seqs, order[:, : self.elites, None, None], axis=1)
            mean = el.mean(axis=1)
            std = np.maximum(el.std(axis=1), 0.05)
            top = cost[np.arange(n), order[:, 0]]
            better = top < best_cost
            best[better] = seqs[np.arange(n), order[:, 0]][better]
            best_cost = np.minimum(best_cost, top)
        self.current = best[:, 0]
        if self.replan >= self.B:  # shift by the blocks applied, for the warm start
            k = min(self.replan // self.B, nb - 1)
            self.mean = np.concatenate([best[:, k:], np.repeat(best[:, -1:], k, axis=1)], axis=1)
        else:
            self.mean = best

    def act(self, sim: DCManager, obs: np.ndarray) -> np.ndarray:
        if self.t % self.replan == 0:
            self._plan(sim)
        self.t += 1
        return self.fam.action_to_physical(self.current)


def make_controller(ctx: Context, seed: int = 0) -> MPCController:
    b = ctx.budget
    return MPCController(
        ctx.fam,
        horizon=b.mpc_horizon,
        block=b.mpc_block,
        replan=b.mpc_replan,
        samples=b.mpc_samples,
        iters=b.mpc_iters,
        elites=b.mpc_elites,
        ew=ctx.ew,
        ww=ctx.ww,
        seed=seed,
    )


def prepare(ctx: Context) -> Method:
    b = ctx.budget
    specs: Sequence[Spec] = ctx.specs[: b.mpc_specs]
    return Method(
        key="mpc",
        label="MPC on the true model (reference)",
        make=lambda env_specs: make_controller(ctx),
        info={
            "horizon_steps": b.mpc_horizon,
            "block_steps": b.mpc_block,
            "replan_steps": b.mpc_replan,
            "samples": b.mpc_samples,
            "iters": b.mpc_iters,
            "elites": b.mpc_elites,
            "n_specs": len(specs),
        },
        specs=list(specs),
        deployable=False,
    )
