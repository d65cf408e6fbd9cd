from __future__ import annotations

import json
from pathlib import Path

import pytest

from offline.evaluation.cli import main


def test_cli_method_list_matches_the_runner() -> None:
    from offline.evaluation.cli import METHODS
    from offline.evaluation.runner import ALL_METHODS

    assert tuple(METHODS) == tuple(ALL_METHODS)


def test_register_adds_evaluate_to_a_parser() -> None:
    import argparse

    from offline.evaluation.cli import register

    p = argparse.ArgumentParser()
    register(p.add_subparsers(dest="cmd"))
    args = p.parse_args(["evaluate", "--family", "a", "--budget", "quick", "--methods", "pid,mpc"])
    assert args.cmd == "evaluate" and args.budget == "quick" and callable(args.func)


EXPECTED = [
    "table1.md",
    "table1.csv",
    "bars.md",
    "bars.csv",
    "summary.csv",
    "results.md",
    "budget.json",
    "episodes_a.csv",
    "fig7_temperature_error.png",
    "fig8_40_day_operation.png",
    "fig9_hyper_vs_cpn_a.png",
]


def test_evaluate_cli_on_a_tiny_artefact(tiny_models: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "results"
    rc = main(
        [
            "evaluate",
            "--family",
            "a",
            "--budget",
            "smoke",
            "--out",
            str(out),
            "--models",
            str(tiny_models),
            "--cache",
            str(tmp_path / "cache"),
            "--methods",
            "pid,fixed_drl,cpn,dcopilot,oracle,mpc",
        ]
    )
    assert rc == 0
    for f in EXPECTED:
        assert (out / f).exists(), f
    for m in ("pid", "fixed_drl", "cpn", "dcopilot", "oracle", "mpc"):
        d = json.loads((out / "raw" / "a" / f"{m}.json").read_text())
        assert d["rows"] and all(r["temperature_violation"] >= 0 for r in d["rows"])
    assert "Table I analogue" in capsys.readouterr().out
    t1 = (out / "table1.md").read_text()
    assert "**" in t1 and "DCoPilot" in t1
    # every table names the artefact it was made with (version and manifest hash) and the command
    from policy_artefact import load_artefact

    art = load_artefact(tiny_models / "a")
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["artefacts"]["a"] == {
        "family": "a",
        "version": art.artefact_version,
        "version_hash": art.version_hash,
        "committed": True,
    }
    stamp = f"{art.artefact_version} ({art.version_hash[:12]})"
    for name in ("table1.md", "bars.md", "results.md"):
        text = (out / name).read_text()
        assert stamp in text and "--methods pid,fixed_drl,cpn,dcopilot,oracle,mpc" in text, name
    assert (out / "table1.csv").read_text().splitlines()[-1] == f"artefact,{stamp}"
    assert "Worst case and the cost of a new specification" in (out / "results.md").read_text()
    summary = (out / "summary.csv").read_text().splitlines()
    assert "artefact_version" in summary[0] and all(art.artefact_version in r for r in summary[1:])
    # tables can be rebuilt from raw results alone; the stamp still names the run that made the numbers
    assert main(["evaluate", "--tables-only", "--out", str(out)]) == 0
    assert "--methods pid,fixed_drl,cpn,dcopilot,oracle,mpc" in (out / "table1.md").read_text()
    run = json.loads((out / "run.json").read_text())
    assert "--tables-only" in run["tables_rebuilt_by"] and "--tables-only" not in run["command"]


@pytest.mark.slow
def test_evaluate_cli_ablations_on_a_tiny_artefact(tiny_models: Path, tmp_path: Path) -> None:
    out = tmp_path / "results"
    rc = main(
        [
            "evaluate",
            "--family",
            "a",
            "--budget",
            "smoke",
            "--out",
            str(out),
            "--models",
            str(tiny_models),
            "--cache",
            str(tmp_path / "cache"),
            "--methods",
            "abl,piecewise,dcopilot_small,dcopilot",
        ]
    )
    assert rc == 0
    for m in ("abl", "piecewise", "dcopilot_small"):
        assert (out / "raw" / "a" / f"{m}.json").exists(), m
    assert (out / "fig11_reward_forms_a.png").exists()
