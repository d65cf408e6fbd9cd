from __future__ import annotations

from offline.evaluation import tables


def _rows(viol: float, hvac: float, n: int = 2) -> list[dict]:
    return [
        {
            "spec": f"s{i}",
            "seed": sd,
            "temperature_violation": viol,
            "humidity_violation": 0.0,
            "temperature_mae": 0.3,
            "max_temperature_violation": viol * 2,
            "hvac_energy": hvac,
            "water": 1.0,
            "it_energy": 100.0,
            "pue": 1 + hvac / 100.0,
            "wue": 0.01,
            "objective": hvac / 100.0,
        }
        for i in range(n)
        for sd in (0, 1)
    ]


def test_table_bolds_the_best_and_skips_infeasible_objectives() -> None:
    raw = {
        "a": {
            "pid": {"key": "pid", "label": "PID", "rows": _rows(0.10, 30.0)},
            "fixed_drl": {
                "key": "fixed_drl",
                "label": "Fixed",
                "rows": _rows(0.90, 10.0),
            },  # cheap but violates
            "dcopilot": {"key": "dcopilot", "label": "DCoPilot", "rows": _rows(0.01, 25.0)},
            "mpc": {"key": "mpc", "label": "MPC", "rows": _rows(0.0, 5.0), "deployable": False},
        }
    }
    summary = tables.summary_table(raw)
    md, csv_rows = tables.table1(summary, raw)
    lines = {ln.split("|")[1].strip(): ln for ln in md.splitlines()[2:]}
    assert "**0.010**/**1.2500**" in lines["DCoPilot"]
    assert "**" not in lines["Fixed"]  # lowest PUE, but its violation exceeds the bar
    assert "**" not in lines["MPC"]  # a reference, never bold
    assert "**" not in lines["PID"]
    assert csv_rows[0][0] == "method" and all("**" not in c for row in csv_rows for c in row)
    _, bars = tables.bars(summary)
    assert bars[0]["lowest_zero_shot_violation"] and bars[0]["violation_le_0.2"]
    assert abs(bars[0]["gap_to_mpc"] - 4.0) < 1e-9  # (25 - 5) / 5


def test_spread_is_over_seeds() -> None:
    rows = _rows(0.1, 10.0)
    for r in rows:
        r["temperature_violation"] = 0.1 if r["seed"] == 0 else 0.3
    s = tables.summarise(rows)
    assert abs(s["temperature_violation"] - 0.2) < 1e-12 and abs(s["temperature_violation_std"] - 0.1) < 1e-12
    assert s["worst_temperature_violation"] == 0.3
