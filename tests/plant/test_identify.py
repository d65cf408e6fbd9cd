"""`plant identify`: mu from a BMS trend log of the plant, unit conversion, and every refusal naming its point.

One 6-day log of a perturbed zone-1 scene (0.7x airflow, 2x thermal capacity, 30 % idle floor, 110 servers
of 0.8 kW, IT power +4 %/K of inlet above 22 C) is generated once; the full 14-day bar over the variants is scripts/eval_identify.py.
"""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from plant.identify.cli import run_identify
from plant.identify.fit import FitOptions, identify
from plant.identify.generate import COLUMNS, TIMESTAMP_COLUMN, simulate_log, write_log
from plant.identify.parameters import mu_of_scene
from plant.identify.trendlog import TrendLogError, load_point_map, read_trend_log
from plant.scene import load_scene

SERVERS = 110.0
PEAK_KW = 0.8


def perturbed_scene():
    s = load_scene("zone1")
    room = dict(s.room, mass_heat_capacity=2.0 * s.room["mass_heat_capacity"])
    acu = dict(
        s.acu, design_airflow=0.7 * s.acu["design_airflow"], design_fan_power=0.7 * s.acu["design_fan_power"]
    )
    rack = dict(s.rack, server_peak_power=PEAK_KW, server_idle_power=0.3 * PEAK_KW, inlet_sensitivity=0.04,
                inlet_reference_temperature=22.0)  # fmt: skip
    return replace(s, room=room, acu=acu, rack=rack)


@pytest.fixture(scope="module")
def trend(tmp_path_factory) -> tuple[Path, Path, dict]:
    # 8 days (the bar's logs are 14): from 6 days the inlet slope's sampling error reached 11 % on one seed
    # (-11 %, +5 % on seeds 3, 4; -3.5 % from 8 days of seed 3), once the plant stopped starting from a
    # synthetic 10 K-too-cold supply reading whose first-hour dip happened to excite the slope
    series = simulate_log("a", perturbed_scene(), SERVERS, days=8.0, seed=3)
    path = write_log(series, tmp_path_factory.mktemp("log") / "site.csv", seed=3, gaps=1)
    return path, path.with_suffix(".points.yaml"), series


def _rewrite(src: Path, dst: Path, column: str, fn) -> Path:
    """Copy a CSV with `fn(row_index, value) -> value` applied to one column."""
    rows = list(csv.reader(src.open()))
    j = rows[0].index(column)
    for i, r in enumerate(rows[1:]):
        r[j] = fn(i, r[j])
    with dst.open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    return dst


def _points(src: Path, dst: Path, **changes) -> Path:
    doc = yaml.safe_load(src.read_text())
    for q, spec in changes.items():
        if spec is None:
            del doc["points"][q]
        else:
            doc["points"][q] = spec
    dst.write_text(yaml.safe_dump(doc))
    return dst


def test_identifies_a_perturbed_scene_within_10_percent(trend):
    path, points, _ = trend
    log = read_trend_log(path, load_point_map(points))
    ident = identify(log, load_scene("zone1"), FitOptions(holdout_days=2, bootstrap=4))
    truth = mu_of_scene(perturbed_scene(), SERVERS).as_dict()
    est = ident.mu.as_dict()
    assert abs(truth["inlet_sensitivity"] - 4.0 / 1.12) < 1e-9  # stated at the 25 C reference inlet
    for name in (
        "it_design_load",
        "airflow_per_it_kw",
        "thermal_capacity",
        "idle_fraction",
        "inlet_sensitivity",
    ):
        assert abs(est[name] - truth[name]) <= 0.10 * truth[name], (name, est[name], truth[name])
        assert ident.identified[name] and ident.spread[name] < 0.1 * truth[name]
    assert len(ident.holdout_rmse) >= 1 and max(ident.holdout_rmse) <= 0.3, ident.holdout_rmse
    # the fit moved away from the template scene it started from (25 kg/s, 60 MJ/K), towards the truth
    assert ident.room.m_design < 0.8 * 25.0 and ident.room.c_mass > 1.6 * 60e3


def test_cli_writes_a_loadable_calibrated_scene(trend, tmp_path, capsys):
    path, points, _ = trend
    out = tmp_path / "site.yaml"
    assert run_identify(path, points, "a", out, holdout_days=2, bootstrap=2) == 0
    printed = capsys.readouterr().out
    assert "it_design_load" in printed and "free-run" in printed and "server_units" in printed
    scene = load_scene(out)
    mu = mu_of_scene(scene).as_dict()
    truth = mu_of_scene(perturbed_scene(), SERVERS).as_dict()
    for name, x in truth.items():  # the calibrated scene carries the identified mu (round trip)
        assert abs(mu[name] - x) <= 0.1 * x, (name, mu[name], x)
    assert abs(scene.acu["design_airflow"] - 17.5) < 1.75


def test_units_are_converted(trend):
    path, points, series = trend
    log = read_trend_log(path, load_point_map(points))
    assert dict(COLUMNS)["zone_air_temperature"][1] == "F" and dict(COLUMNS)["it_power"][1] == "W"
    t = series["time"]
    for q in ("zone_air_temperature", "it_power", "workload_utilisation", "outdoor_dry_bulb", "airflow"):
        got = log.values[q]
        want = np.interp(log.time, t, series[q])
        ok = np.isfinite(got)
        tol = {"it_power": 0.02 * want.max(), "airflow": 1e-3, "workload_utilisation": 1e-3}.get(q, 0.15)
        assert np.max(np.abs(got[ok] - want[ok])) < tol, q


def test_epoch_timestamps_and_parquet(trend, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    import pyarrow as pa

    path, points, _ = trend
    rows = list(csv.reader(path.open()))
    head, body = rows[0], rows[1:]
    from datetime import datetime

    cols = {h: [r[i] for r in body] for i, h in enumerate(head)}
    cols[TIMESTAMP_COLUMN] = [
        datetime.fromisoformat(x.replace("Z", "+00:00")).timestamp() for x in cols[TIMESTAMP_COLUMN]
    ]
    table = pa.table({k: [float(x) if x != "" else None for x in v] for k, v in cols.items()})
    pq.write_table(table, tmp_path / "site.parquet")
    a = read_trend_log(path, load_point_map(points))
    b = read_trend_log(tmp_path / "site.parquet", load_point_map(points))
    np.testing.assert_allclose(a.time, b.time)
    np.testing.assert_allclose(
        a.values["zone_air_temperature"], b.values["zone_air_temperature"], equal_nan=True
    )


def test_refusals_name_the_point(trend, tmp_path):
    path, points, _ = trend
    pm = load_point_map(points)
    # missing from the point map
    with pytest.raises(TrendLogError, match=r"^point it_power: missing"):
        read_trend_log(path, load_point_map(_points(points, tmp_path / "p1.yaml", it_power=None)))
    # column not in the log
    bad_col = {"column": "NO-SUCH-COLUMN", "unit": "C"}
    with pytest.raises(TrendLogError, match=r"^point supply_air_temperature: column 'NO-SUCH-COLUMN'"):
        read_trend_log(
            path, load_point_map(_points(points, tmp_path / "p2.yaml", supply_air_temperature=bad_col))
        )
    # wrong unit: the zone temperature is in F but declared C
    zone_c = {"column": pm["points"]["zone_air_temperature"]["column"], "unit": "C"}
    with pytest.raises(TrendLogError, match=r"^point zone_air_temperature: .*look like F - wrong unit"):
        read_trend_log(
            path, load_point_map(_points(points, tmp_path / "p3.yaml", zone_air_temperature=zone_c))
        )
    # a unit that is not a unit of that quantity
    with pytest.raises(TrendLogError, match=r"^point it_power: unit 'C' is not one of"):
        load_point_map(_points(points, tmp_path / "p4.yaml", it_power={"column": "x", "unit": "C"}))
    # implausible values
    col = dict(COLUMNS)["supply_air_temperature"][0]
    spiky = _rewrite(path, tmp_path / "spiky.csv", col, lambda i, v: "95" if i == 100 else v)
    with pytest.raises(TrendLogError, match=r"^point supply_air_temperature: .*implausible value"):
        read_trend_log(spiky, pm)
    # too few days
    short = tmp_path / "short.csv"
    lines = path.read_text().splitlines()
    short.write_text("\n".join(lines[: 1 + 96 * 3]) + "\n")
    with pytest.raises(TrendLogError, match=r"^point \w+: too few days"):
        identify(read_trend_log(short, pm), load_scene("zone1"), FitOptions(holdout_days=2))
    # no excitation: a supply-air temperature that never moves
    flat = _rewrite(path, tmp_path / "flat.csv", col, lambda i, v: v and "18.00")
    with pytest.raises(TrendLogError, match=r"^point supply_air_temperature: no excitation"):
        identify(read_trend_log(flat, pm), load_scene("zone1"), FitOptions(holdout_days=2))


def test_cli_refusal_exits_2(trend, tmp_path, capsys):
    path, points, _ = trend
    p = _points(points, tmp_path / "p.yaml", outdoor_dry_bulb=None)
    assert run_identify(path, p, "a", None) == 2
    assert "point outdoor_dry_bulb: missing" in capsys.readouterr().err


@pytest.mark.parametrize("variant", [None, "z1-light"])
def test_trendlog_cli_writes_the_plant_it_names(variant, tmp_path, capsys):
    """`python -m plant trendlog [--variant NAME]`: the log of that plant, its true mu printed."""
    from plant.__main__ import main
    from plant.variants import variant_scene

    argv = ["trendlog", "--out", str(tmp_path / "cli.csv"), "--days", "1", "--seed", "2"]
    assert main(argv + (["--variant", variant] if variant else [])) == 0
    scene = variant_scene(variant, "a") if variant else load_scene("zone1")
    ref = write_log(simulate_log("a", scene, 120.0, days=1.0, seed=2), tmp_path / "ref.csv", seed=2)
    assert (tmp_path / "cli.csv").read_bytes() == ref.read_bytes()
    assert (tmp_path / "cli.points.yaml").is_file()
    c = mu_of_scene(scene, 120.0).as_dict()["thermal_capacity"]
    assert f"thermal_capacity={c:.4g}" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--variant", "z1-light", "--scene", "zone1"], "not both"),
        (["--variant", "z2-leakage"], "is for families ['b', 'c'], not 'a'"),
        (["--variant", "no-such-variant"], "unknown plant variant 'no-such-variant'"),
    ],
)
def test_trendlog_cli_refusals_exit_2(extra, message, tmp_path, capsys):
    from plant.__main__ import main

    assert main(["trendlog", "--out", str(tmp_path / "x.csv"), "--days", "1", *extra]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_a_log_colder_than_the_servers_knee_says_so(tmp_path):
    """Servers whose fans ramp above a 24 C inlet, in a room the fallback holds at its lowest SLA (22 C): the log cannot
    show the knee, and the result says so by name (the slope stated is the logged range's, ~0 %/K)."""
    s = load_scene("zone1")
    rack = dict(s.rack, inlet_sensitivity=0.072, inlet_reference_temperature=24.0)
    series = simulate_log("a", replace(s, rack=rack), SERVERS, setpoint=22.0, days=4.0, seed=1)
    path = write_log(series, tmp_path / "cold.csv", seed=1)
    log = read_trend_log(path, load_point_map(path.with_suffix(".points.yaml")))
    ident = identify(log, load_scene("zone1"), FitOptions(holdout_days=1, bootstrap=2))
    note = [n for n in ident.notes if n.startswith("inlet_sensitivity: the training days' warmest zone air")]
    assert len(note) == 1 and "25 C is not in the data" in note[0], ident.notes
    mark = {e.parameter: e for e in ident.extrapolated}["inlet_sensitivity"]  # the typed mark (issue 25)
    assert mark.quantity == "server_inlet_temperature" and mark.high < 24.0
    assert abs(ident.mu.as_dict()["inlet_sensitivity"]) < 1.0  # %/K: flat below the knee
    assert float(series["zone_air_temperature"].max()) < 24.0
