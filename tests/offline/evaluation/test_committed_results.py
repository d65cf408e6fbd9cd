"""The committed ``results/`` were made with the committed artefacts, say so in every table, and carry the
meta-RL baselines (issue 26): a rebuilt artefact fails this until the evaluation is rerun."""

from __future__ import annotations

import csv
import hashlib
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
RESULTS, MODELS = ROOT / "results", ROOT / "models"
FAMILIES = ("a", "b", "c", "d", "e")


@pytest.fixture(scope="module")
def provenance() -> dict:
    return json.loads((RESULTS / "provenance.json").read_text())


def test_every_family_was_evaluated_with_its_committed_artefact(provenance: dict) -> None:
    for f in FAMILIES:
        used = provenance["artefacts"][f]
        manifest = (MODELS / f / "manifest.json").read_bytes()
        assert hashlib.sha256(manifest).hexdigest() == used["version_hash"], f
        assert json.loads(manifest)["artefact_version"] == used["version"] and used["committed"] is True


def test_every_table_names_the_artefacts_and_the_command(provenance: dict) -> None:
    stamps = [f"{a['version']} ({a['version_hash'][:12]})" for a in provenance["artefacts"].values()]
    assert provenance["command"].startswith("python -m offline.evaluation evaluate")
    for name in ("table1.md", "bars.md", "results.md"):
        text = (RESULTS / name).read_text()
        assert all(s in text for s in stamps) and provenance["command"] in text, name
    for f in FAMILIES:
        art = provenance["artefacts"][f]
        md = (RESULTS / "transfer" / f"transfer_{f}.md").read_text()
        assert f"{art['version']} ({art['version_hash'][:12]})" in md, f


def test_maml_and_pearl_are_in_every_family_and_in_fig10() -> None:
    with open(RESULTS / "summary.csv") as fh:
        rows = list(csv.DictReader(fh))
    for f in FAMILIES:
        for m in ("maml", "pearl"):
            r = next((r for r in rows if r["family"] == f and r["method"] == m), None)
            assert r is not None, (f, m)
            assert float(r["meta_env_steps"]) > 0 and float(r["adapt_experience_steps"]) > 0
            assert float(r["worst_temperature_violation"]) >= float(r["temperature_violation"]) >= 0
    fig10 = json.loads((RESULTS / "raw" / "a" / "fig10.json").read_text())
    assert {"maml", "pearl", "dcopilot"} <= set(fig10["methods"])
    for f in FAMILIES:
        with open(RESULTS / "transfer" / f"transfer_{f}.csv") as fh:
            methods = {r["method"] for r in csv.DictReader(fh)}
        assert {"dcopilot", "pid", "maml", "pearl"} <= methods, f
