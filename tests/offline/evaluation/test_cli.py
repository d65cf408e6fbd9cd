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
    # tables can be rebuilt from raw results alone
    assert main(["evaluate", "--tables-only", "--out", str(out)]) == 0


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
