"""A small trained test artefact: a hypernetwork behaviour-cloned from the plant's PI controller.

Until the offline pipeline ships ``models/a``, the closed-loop test needs a policy that actually controls
the plant. This builds one in seconds: PI rollouts over a (server_units, setpoint) grid, a tiny
hypernetwork fitted with the Gaussian NLL, and an in-process evaluation written into the manifest in the
offline pipeline's shape (``evaluation.summary.hyper_over_seeds``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

EVAL_MU, EVAL_PSI, EVAL_SEED = {"server_units": 125.0}, {"temperature_setpoint": 24.0}, 7


def _rollout(family: str, mu: dict, psi: dict, seed: int, act) -> tuple[list, list, list]:
    from plant import get_family, make_env

    fs = get_family(family)
    env = make_env(family, mu=mu, psi=psi, seed=seed, days=1)
    o, _ = env.reset(seed=seed)
    obs, acts, viol = [], [], []
    while True:
        phys = fs.obs_to_physical(o)
        a_phys = act(dict(zip(fs.obs_names, phys, strict=True)), phys)
        obs.append(phys)
        acts.append(fs.physical_to_action(a_phys))
        o, _, term, trunc, info = env.step(acts[-1])
        viol.append(info["temperature_violation"])
        if term or trunc:
            return obs, acts, viol


def build_bc_artefact(dest: Path, family: str = "a", steps: int = 400):
    import torch
    from artefact_fixtures import make_test_artefact

    from offline.common.hypernet import HyperNetwork, gaussian_nll, main_policy_forward
    from plant.controllers import PIController
    from plant.spec import get_family
    from policy_artefact import load_artefact, normalise_spec, write_artefact

    fam = get_family(family).as_dict()
    base = make_test_artefact(
        dest,
        fam,
        seed=0,
        hidden=(32, 32),
        hyper_hidden=(64, 64),
        mu_estimator={"kind": "linear_power", "idle_kw_per_unit": 0.5, "peak_kw_per_unit": 1.0},
    )
    X, M, P, A = [], [], [], []
    for n in (100.0, 125.0, 150.0):
        for sp in (22.0, 24.5, 27.0):
            pi = PIController.for_family(family, ki=0.0)  # proportional only: a function of the observation
            psi = {"temperature_setpoint": sp}

            def act(d, _phys, pi=pi, psi=psi):
                out = pi.act(d, psi)
                return np.array([out[k] for k in base.action_names])

            obs, acts, _ = _rollout(family, {"server_units": n}, psi, int(n + sp), act)
            X += obs
            A += acts
            M += [[n]] * len(obs)
            P += [[sp]] * len(obs)
    X = (np.array(X) - base.obs_mean) * base.obs_inv_std
    mu_n = normalise_spec(np.array(M), base.mu_low, base.mu_high)
    psi_n = normalise_spec(np.array(P), base.psi_low, base.psi_high)
    t = [torch.tensor(np.asarray(v), dtype=torch.float32) for v in (mu_n, psi_n, X, np.array(A))]
    torch.manual_seed(0)
    torch.set_num_threads(1)
    net = HyperNetwork(1, 1, base.spec, embed_dim=32, hidden=(64, 64))
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    for _ in range(steps):
        idx = torch.randint(0, len(X), (128,))
        mean, log_std = main_policy_forward(net(t[0][idx], t[1][idx]), t[2][idx], base.spec)
        loss = gaussian_nll(mean, log_std, t[3][idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
    manifest = {k: v for k, v in base.manifest.to_json().items() if k not in ("files", "schema_version")}
    manifest["hypernetwork"] = net.config()
    manifest["artefact_version"] = "bc-test"
    tmp = write_artefact(dest, manifest, {"hypernet": net.state_dict()})
    gen = tmp.generate(EVAL_MU, EVAL_PSI)
    _, _, viol = _rollout(family, EVAL_MU, EVAL_PSI, EVAL_SEED, lambda _d, phys: gen.action(phys))
    manifest["evaluation"] = {
        "summary": {
            "hyper_over_seeds": {
                "mean_temperature_violation": float(np.mean(viol)),
                "worst_temperature_violation": float(np.max(viol)),
            }
        },
        "note": "behaviour-cloned PI test artefact; evaluated in process on the closed-loop test spec",
    }
    write_artefact(dest, manifest, {"hypernet": net.state_dict()})
    return load_artefact(dest)
