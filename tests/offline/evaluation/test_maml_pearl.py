"""MAML and PEARL are real meta-RL methods: tiny models, meta-trained on family (a)'s training grid with the
committed artefact's reward form, adapt to held-out specs (the protocol's) and earn a higher return there than
unadapted, and they fail when the adaptation is fed another spec's experience (the negative check). Seeded:
every number below is deterministic on CPU with one thread."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from offline.common.types import Spec
from offline.evaluation.base import Context
from offline.evaluation.budgets import SMOKE
from offline.evaluation.metarl_settings import MAMLSettings, PEARLSettings

MODELS = Path(__file__).resolve().parents[3] / "models"
EVAL_SEEDS = list(range(900, 908))  # disjoint from training, adaptation and protocol seeds


@pytest.fixture(scope="module")
def ctx(tmp_path_factory: pytest.TempPathFactory) -> Context:
    from offline.evaluation.runner import make_context

    torch.set_num_threads(1)
    c = make_context("a", SMOKE, MODELS, tmp_path_factory.mktemp("cache"), tmp_path_factory.mktemp("work"))
    assert c.reward_source and c.artefact is not None  # the artefact's selected reward form
    return c


@pytest.fixture(scope="module")
def ctx3(ctx: Context) -> Context:
    """The same envelope on a 3 x 3 grid (corners, edge midpoints, centre) for the tiny meta-trainings."""
    grid = ctx.cfg.grid.model_copy(update={"n_mu": 3, "n_psi": 3})
    return dataclasses.replace(ctx, cfg=ctx.cfg.model_copy(update={"grid": grid}))


def far_spec(ctx: Context, spec: Spec) -> Spec:
    """The same servers, the setpoint 3 C away (inside the envelope): a wrong spec to adapt on."""
    v = ctx.fam.psi[0]
    sp = spec.psi_dict[v.name]
    other = sp + 3.0 if sp + 3.0 <= v.high else sp - 3.0
    return Spec.make(spec.mu_dict, {**spec.psi_dict, v.name: other})


MAML_TINY = MAMLSettings(iterations=40, tasks=6, episodes=4, horizon=32)


@pytest.mark.slow
def test_maml_adaptation_improves_the_return_on_held_out_specs(ctx: Context) -> None:
    from offline.evaluation import maml

    meta = maml.meta_train(ctx, MAML_TINY)
    assert meta["env_steps"] == 40 * 2 * 6 * 4 * 32
    theta = meta["theta"]
    H = MAML_TINY.horizon
    gains, wrong_gains = [], []
    for j, spec in enumerate(ctx.specs):
        before = maml.episode_return(ctx, theta, spec, EVAL_SEEDS, H)
        own = maml.adapt_to(ctx, theta, spec, MAML_TINY, j)
        wrong = maml.adapt_to(ctx, theta, far_spec(ctx, spec), MAML_TINY, j)
        assert own["experience_steps"] == 4 * 32 and own["grad_steps"] == 1
        after = maml.episode_return(ctx, own["theta"], spec, EVAL_SEEDS, H)
        after_wrong = maml.episode_return(ctx, wrong["theta"], spec, EVAL_SEEDS, H)
        print(
            f"MAML {spec.key()}: before {before:.1f}, adapted {after:.1f}, adapted elsewhere {after_wrong:.1f}"
        )
        gains.append((after - before) / abs(before))
        wrong_gains.append((after_wrong - before) / abs(before))
    # every held-out spec gains (one noisy policy-gradient step: 18-98 % over three adaptation seeds, docs)
    assert min(gains) > 0.1 and np.mean(gains) > 0.3
    assert np.mean(gains) > np.mean(wrong_gains) + 0.3  # the gain comes from that spec's own experience


PEARL_TINY = PEARLSettings(iterations=60, grad_steps=40, meta_batch=9, batch=128, context=16)


@pytest.mark.slow
def test_pearl_inferred_context_improves_the_return_on_held_out_specs(ctx3: Context) -> None:
    from offline.evaluation import pearl

    ctx = ctx3
    meta = pearl.meta_train(ctx, PEARL_TINY)
    agent = pearl.load_agent(ctx, PEARL_TINY, meta["state"])
    H, L = PEARL_TINY.horizon, PEARL_TINY.latent
    gains, wrong_gains = [], []
    for j, spec in enumerate(ctx.specs):
        z_own = agent.posterior_mean(pearl.context_at(ctx, agent, spec, PEARL_TINY, 77 + j)[None])[0]
        c_far = pearl.context_at(ctx, agent, far_spec(ctx, spec), PEARL_TINY, 77 + j)
        z_far = agent.posterior_mean(c_far[None])[0]
        prior = pearl.fixed_z_return(ctx, agent, spec, np.zeros(L), EVAL_SEEDS, H)
        own = pearl.fixed_z_return(ctx, agent, spec, z_own, EVAL_SEEDS, H)
        wrong = pearl.fixed_z_return(ctx, agent, spec, z_far, EVAL_SEEDS, H)
        online = pearl.online_return(ctx, agent, PEARL_TINY, spec, EVAL_SEEDS, H)  # as deployed
        print(
            f"PEARL {spec.key()}: prior z {prior:.1f}, inferred z {own:.1f}, other spec's z {wrong:.1f}, "
            f"online {online:.1f}"
        )
        gains.append((own - prior) / abs(prior))
        wrong_gains.append((wrong - prior) / abs(prior))
        # as deployed (z from the zone's own last transitions, re-inferred every step) vs the prior's z
        assert online > prior + 0.2 * abs(prior)
    assert np.mean(gains) > 0.2  # z from one 16-step context of the spec itself (noisier: 16-98 %, docs)
    assert np.mean(gains) > np.mean(wrong_gains) + 0.5  # another spec's transitions mislead it


def test_both_run_as_evaluation_methods_and_record_their_cost(ctx: Context, tmp_path: Path) -> None:
    from offline.evaluation.runner import run_family

    status = run_family(
        "a", SMOKE, ["maml", "pearl"], tmp_path, MODELS, tmp_path / "cache", tmp_path / "work", figures=False
    )
    assert status == {"maml": "ok", "pearl": "ok"}
    m = json.loads((tmp_path / "raw" / "a" / "maml.json").read_text())
    s = SMOKE.maml
    assert m["info"]["meta_env_steps"] == s.iterations * 2 * s.tasks * s.episodes * s.horizon
    assert m["info"]["adapt_experience_steps"] == s.episodes * s.horizon
    assert m["info"]["adapt_grad_steps"] == s.inner_steps and m["info"]["meta_train_s"] > 0
    p = json.loads((tmp_path / "raw" / "a" / "pearl.json").read_text())
    grid = ctx.cfg.grid.n_mu * ctx.cfg.grid.n_psi
    assert p["info"]["meta_env_steps"] == SMOKE.pearl.iterations * grid * SMOKE.pearl.horizon
    assert p["info"]["adapt_experience_steps"] == SMOKE.pearl.context and p["info"]["adapt_grad_steps"] == 0
    for rec in (m, p):
        n = len(SMOKE.seeds) * len(ctx.specs)
        assert len(rec["rows"]) == n and all(np.isfinite(r["temperature_violation"]) for r in rec["rows"])


def test_settings_reject_what_the_methods_cannot_run() -> None:
    with pytest.raises(ValueError, match=r"maml.episodes must be >= 2"):
        MAMLSettings(episodes=1)  # no baseline: every advantage would be zero
    with pytest.raises(ValueError, match=r"pearl.context must be in 1..horizon \(32\), got 40"):
        PEARLSettings(context=40)
    with pytest.raises(ValueError, match=r"pearl.grad_steps must be >= 1"):
        PEARLSettings(grad_steps=0)


def _tiny_maml_data(seed: int) -> tuple[dict, dict]:
    g = torch.Generator().manual_seed(seed)

    def task() -> dict:
        return {
            "obs": torch.randn(2, 10, 3, generator=g),
            "act": torch.randn(2, 10, 2, generator=g),
            "adv": torch.randn(2, 10, generator=g),
            "logp": torch.randn(2, 10, generator=g) - 2.0,
        }

    return task(), task()


@pytest.mark.parametrize("first_order", [False, True])
def test_maml_meta_gradient_flows_through_the_inner_step(first_order: bool) -> None:
    """torch.func's meta-gradient equals autograd's through an explicit inner step (create_graph), and the
    first-order variant equals the one with the inner gradient detached, which differs."""
    from offline.evaluation.maml import MAML, MainPolicy, log_prob
    from policy_artefact.architecture import MainPolicySpec

    mspec = MainPolicySpec(3, 2, (8,))
    pol = MainPolicy(mspec, -1.0, 0)
    s = MAMLSettings(inner_lr=0.3, inner_steps=2, first_order=first_order)
    tr, val = _tiny_maml_data(1)
    m = MAML(pol, s)
    m.meta_loss(dict(pol.named_parameters()), tr, val).backward()
    got = {k: v.grad.clone() for k, v in pol.named_parameters()}

    def reference(detach: bool) -> dict[str, torch.Tensor]:
        p0 = {k: v.detach().clone().requires_grad_() for k, v in pol.named_parameters()}
        total = torch.zeros(())
        for b in range(2):
            q = dict(p0)
            for _ in range(s.inner_steps):
                ratio = torch.exp(log_prob(pol, q, tr["obs"][b], tr["act"][b]) - tr["logp"][b])
                inner = -(ratio * tr["adv"][b]).mean()
                gs = torch.autograd.grad(inner, list(q.values()), create_graph=not detach)
                q = {k: v - s.inner_lr * gi for (k, v), gi in zip(q.items(), gs, strict=True)}
            ratio = torch.exp(log_prob(pol, q, val["obs"][b], val["act"][b]) - val["logp"][b])
            adv = val["adv"][b]
            total = total - torch.minimum(ratio * adv, ratio.clamp(0.8, 1.2) * adv).mean()
        (total / 2).backward()
        return {k: v.grad for k, v in p0.items() if v.grad is not None}

    want, other = reference(detach=first_order), reference(detach=not first_order)
    for k in got:
        assert torch.allclose(got[k], want[k], atol=1e-5), k
    assert max(float((got[k] - other[k]).abs().max()) for k in got) > 1e-3


def test_pearl_posterior_is_the_product_of_the_transition_factors() -> None:
    from offline.evaluation.pearl_sac import Encoder

    torch.manual_seed(0)
    enc = Encoder(4, 16, 3)
    rows = torch.randn(2, 4)
    m_i, v_i = enc(rows[:, None, :])  # each row alone: its own factor
    m, v = enc(rows[None])  # both rows: the product of the two factors
    prec = 1 / v_i[0] + 1 / v_i[1]
    assert torch.allclose(v[0], 1 / prec, rtol=1e-5)
    assert torch.allclose(m[0], (m_i[0] / v_i[0] + m_i[1] / v_i[1]) / prec, rtol=1e-5, atol=1e-6)
    m4, v4 = enc(
        rows[:1].expand(4, -1)[None]
    )  # one transition seen 4 times: same mean, a quarter the variance
    assert torch.allclose(m4[0], m_i[0], atol=1e-6) and torch.allclose(v4[0], v_i[0] / 4, rtol=1e-5)
