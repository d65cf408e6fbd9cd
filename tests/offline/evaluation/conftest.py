"""Fixtures: a tiny artefact (random hypernetwork + CPN) for the CLI tests."""

from __future__ import annotations

from pathlib import Path

import pytest


def tiny_artefact(dest: Path, family: str = "a") -> Path:
    import safetensors.numpy
    from artefact_fixtures import make_test_artefact

    from offline.common.hypernet import ConditionalPolicyNetwork
    from plant.spec import get_family
    from policy_artefact import write_artefact

    fam = get_family(family)
    art = make_test_artefact(dest, fam.as_dict(), seed=0, hidden=(16, 16), hyper_hidden=(32,), embed_dim=8)
    hyper = safetensors.numpy.load((dest / "hypernet.safetensors").read_bytes())
    cpn = ConditionalPolicyNetwork(
        len(fam.mu), len(fam.psi), len(fam.observations), len(fam.actions), hidden=(32,)
    )
    manifest = {k: v for k, v in art.manifest.to_json().items() if k not in ("files", "schema_version")}
    manifest["cpn"] = cpn.config()
    write_artefact(dest, manifest, {"hypernet": hyper, "cpn": cpn.state_dict()})
    return dest


@pytest.fixture(scope="session")
def tiny_models(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("models")
    tiny_artefact(root / "a", "a")
    return root
