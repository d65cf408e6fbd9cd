"""Write the tables of all families found under ``<out>/raw``: ``table1.md/.csv``, ``summary.csv``,
``bars.md/.csv``, ``episodes_<family>.csv`` and ``results.md`` (everything in one page)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from offline.evaluation import provenance, tables


def _status(out: Path) -> dict[str, Any]:
    st = {}
    for p in sorted((out / "raw").glob("*/status.json")):
        st[p.parent.name] = json.loads(p.read_text())
    return st


def write(out: Path, meta: dict[str, Any], models: Path | None = None) -> str:
    """Every table of ``out``, each stamped with the artefact versions it was made with and the command
    (``models``: the artefact root the ``committed`` check of ``provenance.json`` compares with)."""
    raw = tables.load_raw(out)
    if not raw:
        return "no results under " + str(out / "raw")
    prov = provenance.read(out, str(meta.get("command", "")))
    provenance.write(out, prov, models)
    made = f"_Made with {prov.for_families()}._"
    summary = tables.summary_table(raw)
    for r in summary:
        used = prov.artefacts.get(r["family"])
        r["artefact_version"] = used.version if used else ""
        r["artefact_hash"] = used.version_hash if used else ""
    t1_md, t1_csv = tables.table1(summary, raw)
    t1_csv.append(
        ["artefact", *[prov.artefacts[f].short if f in prov.artefacts else "" for f in _fams(t1_csv)]]
    )
    bars_md, bars_rows = tables.bars(summary)
    detail = tables.detail_markdown(summary)
    worst_cost = tables.worst_and_cost_table(summary, raw)
    tables.write_csv(t1_csv, out / "table1.csv")
    tables.write_csv(summary, out / "summary.csv")
    if bars_rows:
        tables.write_csv(bars_rows, out / "bars.csv")
    for fam, ms in raw.items():
        rows = [{"method": k, **r} for k, v in ms.items() for r in v["rows"]]
        tables.write_csv(rows, out / f"episodes_{fam}.csv")
    (out / "table1.md").write_text(
        f"{t1_md}\n\nWorst case and the cost of a new specification:\n\n{worst_cost}\n\n{made}\n"
    )
    (out / "bars.md").write_text(f"{bars_md}\n\n{made}\n")
    st = _status(out)
    notes = []
    for fam, s in st.items():
        for k, v in s["status"].items():
            if v != "ok":
                notes.append(f"- ({fam}) {k}: {v}")
    budgets = {fam: s["budget"]["name"] for fam, s in st.items()}
    names = sorted(set(budgets.values()))
    fams = ",".join(sorted(budgets)) if len(budgets) < 5 else "all"
    reproduce = (
        f"python -m offline.evaluation evaluate --family {fams} --budget {'|'.join(names)} --out {out}"
    )
    text = "\n".join(
        [
            "# DCoPilot evaluation results",
            "",
            f"Reproduce: `{reproduce}` (cached stages are reused; the commands that produced "
            f"these files are listed in `run.json`). Machine: {meta.get('machine')}. Budgets per family: {budgets}.",
            "",
            made,
            "",
            "## Table I analogue (mean over held-out specs and seeds)",
            "",
            "Cells: temperature violation (C) / [humidity violation (%RH) for c /] PUE for o1 / WUE (L/kWh) for o2. "
            "Bold: lowest violation among deployable methods; lowest objective among deployable methods with "
            f"violation <= {tables.VIOLATION_BAR} C (and <= {tables.HUMIDITY_BAR} %RH). MPC is a non-deployable reference and never bold. "
            "'(n specs)': evaluated on the first n held-out specs only.",
            "",
            t1_md,
            "",
            "## Worst case and the cost of a new specification",
            "",
            "Worst episode: the highest 3-day mean violation over specs and seeds; worst step: the largest "
            "violation of any 15-minute step. Cost: what a new specification needs before the method serves it.",
            "",
            worst_cost,
            "",
            "## Temperature MAE to the setpoint",
            "",
            tables.mae_table(summary),
            "",
            "## Bars (issue 6)",
            "",
            bars_md,
            "",
            "## Per method: mean +- spread over seeds, worst case",
            "",
            detail,
            "",
            "## Not run / notes",
            "",
            *(notes or ["- none"]),
            "",
        ]
    )
    (out / "results.md").write_text(text)
    (out / "budget.json").write_text(json.dumps({fam: s["budget"] for fam, s in st.items()}, indent=1))
    return "\n".join(["Table I analogue:", t1_md, "", "Bars:", bars_md])


def _fams(t1_csv: list[list[str]]) -> list[str]:
    """The families of Table I's columns, from its header cells ``(a) s1/o1``."""
    return [h[1] for h in t1_csv[0][1:]]
