"""Fixtures of the emulator tests: an artefact folder the service can load."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def demo_models(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Untrained test artefacts for every family (the emulator's behaviour does not depend on quality)."""
    from artefact_fixtures import make_test_artefact

    from plant.spec import get_family

    root = tmp_path_factory.mktemp("models")
    for fam in "abcde":
        make_test_artefact(root / fam, get_family(fam).as_dict(), seed=1, hidden=(32, 32), hyper_hidden=(64, 64),
                           mu_estimator={"kind": "linear_power", "idle_kw_per_unit": 0.5, "peak_kw_per_unit": 1.0})  # fmt: skip
    return root
