"""Test fixture: a randomly initialised (untrained) artefact, written through the real contract writer.

It builds the hypernetwork with the torch training module (``offline.common.hypernet``), so it lives with
the tests rather than in the torch-free ``policy_artefact`` package. Import it as ``artefact_fixtures``
(``tests/conftest.py`` puts this folder on ``sys.path``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from policy_artefact import Artefact, MainPolicySpec, ManifestDraft, write_artefact


def make_test_artefact(
    dest: str | os.PathLike[str],
    family_spec_dict: Mapping[str, Any],
    seed: int = 0,
    *,
    hidden: tuple[int, ...] = (64, 64),
    hyper_hidden: tuple[int, ...] = (256, 256),
    embed_dim: int = 32,
    head_scale: float = 0.05,
    mu_estimator: Mapping[str, Any] | None = None,
    site: str | None = None,
    scene: bytes | str | os.PathLike[str] | None = None,
    previous_actions: bool = False,
    plant_context: Mapping[str, tuple[float, float]] | None = None,
    nominal_design_airflow: float = 25.0,
) -> Artefact:
    """A randomly initialised (untrained) artefact for tests and demos before real artefacts exist.

    ``family_spec_dict`` is shaped like ``plant.spec.FamilySpec.as_dict()`` (name, observations, actions,
    mu, psi, sla). Observation normalisation comes from the bounds (mean = mid-point, std = half-range);
    action ``conservative`` values default to the offline pipeline's (else the mid-point). The head
    weights are drawn uniformly in ``+-head_scale`` so different specs give visibly different policies.

    ``site`` makes it a site artefact of family ``<name>@<site>`` whose ``site`` block pins ``scene`` (a
    scene YAML, bytes or path; default ``plant/scenes/zone1.yaml``) copied in as ``scene.yaml``.

    ``previous_actions`` declares the previous-action observations of every action (the contract's
    :func:`policy_artefact.previous_action.previous_observations`, after the others; ones the family dict
    already lists, e.g. from ``FamilySpec.with_previous_actions``, are replaced by them), normalised by their
    bounds like the rest.

    ``plant_context`` (plant parameter -> (low, high)) declares plant-context observations
    (:mod:`policy_artefact.plant_context`) after those, with ``nominal_design_airflow`` kg/s.
    """
    import torch

    from offline.common.hypernet import HyperNetwork
    from offline.manifest import CONSERVATIVE
    from policy_artefact.previous_action import previous_observations

    fam = family_spec_dict

    def strip(v: Mapping[str, Any]) -> dict[str, Any]:
        return {k: v[k] for k in ("name", "unit", "low", "high", "description") if k in v}

    obs = [strip(v) for v in fam["observations"]]
    acts = []
    for v in fam["actions"]:
        d = strip(v)
        d["conservative"] = float(
            v.get("conservative", CONSERVATIVE.get(v["name"], 0.5 * (v["low"] + v["high"])))
        )
        d["conservative"] = min(max(d["conservative"], d["low"]), d["high"])
        acts.append(d)
    if previous_actions:
        prev = previous_observations(acts)
        obs = [v for v in obs if v["name"] not in {p["name"] for p in prev}] + prev
    for par, (lo, hi) in (plant_context or {}).items():
        from policy_artefact.plant_context import AIRFLOW, NOMINAL_KEYS, UNITS, context_name

        obs = [v for v in obs if v["name"] != context_name(par)]
        # the airflow's nominal rule is a design airflow (kg/s); another parameter's its range's low end
        nominal = float(nominal_design_airflow) if par == AIRFLOW else float(lo)
        obs.append(
            {"name": context_name(par), "unit": UNITS[par], "low": float(lo), "high": float(hi),
             "plant_parameter": par, NOMINAL_KEYS[par]: nominal}
        )  # fmt: skip
    spec = MainPolicySpec(len(obs), len(acts), tuple(hidden))
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        net = HyperNetwork(len(fam["mu"]), len(fam["psi"]), spec, embed_dim=embed_dim, hidden=hyper_hidden)
        with torch.no_grad():
            torch.nn.init.uniform_(net.head.weight, -head_scale, head_scale)
    manifest: dict[str, Any] = {
        "family": fam["name"] if site is None else f"{fam['name']}@{site}",
        "artefact_version": f"test-{seed}",
        "title": fam.get("title", ""),
        "observations": obs,
        "actions": acts,
        "mu": [strip(v) for v in fam["mu"]],
        "psi": [strip(v) for v in fam["psi"]],
        "sla": dict(fam.get("sla") or {"temperature_band": 1.0}),
        "normalisation": {
            "obs_mean": [0.5 * (v["low"] + v["high"]) for v in obs],
            "obs_std": [0.5 * (v["high"] - v["low"]) for v in obs],
        },
        "main_policy": spec.to_manifest(),
        "hypernetwork": net.config(),
        "mu_estimator": dict(
            mu_estimator or {"kind": "linear_power", "idle_kw_per_unit": 0.6, "peak_kw_per_unit": 1.5}
        ),
        "reward_form": {"source": None, "scores": {}},
        "seeds": {"init": int(seed)},
        "timings": {},
        "evaluation": {"note": "untrained test artefact"},
    }
    extra: dict[str, bytes | os.PathLike[str]] = {}
    if site is not None:
        if scene is None:
            scene = Path(__file__).resolve().parents[1] / "plant" / "scenes" / "zone1.yaml"
        extra["scene.yaml"] = scene if isinstance(scene, bytes) else Path(scene)
        manifest["site"] = {"base_family": fam["name"], "site": site, "scene_file": "scene.yaml"}
    draft = ManifestDraft.model_validate(manifest)  # refused here, naming the field, if malformed
    return write_artefact(dest, draft, {"hypernet": net.state_dict()}, extra_files=extra)
