"""The `identify` and `trendlog` subcommands of `python -m plant`."""

from __future__ import annotations

import sys
from pathlib import Path

from plant.identify.fit import FitOptions, identify
from plant.identify.generate import simulate_log, write_log
from plant.identify.parameters import mu_of_scene
from plant.identify.report import format_identification, write_scene
from plant.identify.report_file import write_report
from plant.identify.trendlog import TrendLogError, load_point_map, read_trend_log
from plant.scene import SceneError, load_scene
from plant.spec import SpecError, get_family
from plant.variants import variant_scene


def run_identify(
    trend_log: Path, points: Path, family: str, out: Path | None, holdout_days: int = 4, bootstrap: int = 16
) -> int:
    """Print the fitted mu and the held-out fit error; write the calibrated scene and, beside it, the report
    (``<scene>.report.md`` with PNG plots). Exit 2 on a refusal."""
    fs = get_family(family)
    try:
        log = read_trend_log(trend_log, load_point_map(points))
        ident = identify(
            log, load_scene(fs.scene), FitOptions(holdout_days=holdout_days, bootstrap=bootstrap)
        )
    except TrendLogError as exc:
        print(f"identify: refused: {exc}", file=sys.stderr)
        return 2
    print(f"family {fs.name} (template scene {fs.scene}), {log.time.size} samples every {log.period_s:g} s")
    print(format_identification(ident))
    print(f"server_units for the committed artefacts: {ident.mu.server_units(_peak(fs.scene)):.1f}")
    if out is not None:
        try:
            write_scene(ident, fs.scene, str(trend_log), out)
        except SceneError as exc:
            print(f"identify: the calibrated scene is outside the scene schema: {exc}", file=sys.stderr)
            return 2
        print(f"calibrated scene written to {out} (load it with plant.load_scene)")
        print(f"report written to {write_report(ident, out, str(trend_log))}")
    return 0


def _peak(scene: str) -> float:
    return float(load_scene(scene).rack["server_peak_power"])


def run_trendlog(
    out: Path,
    family: str,
    scene: str | None,
    server_units: float,
    days: float,
    seed: int,
    variant: str | None = None,
    site_days: float = 0.0,
) -> int:
    """Simulate and write a trend log plus its point map; print the scene's true mu.

    The plant is `variant` (a shipped plant variant for `family`), else `scene`, else the family's scene.
    The first `site_days` run under the controller alone (the site's own controls), the rest with the
    identification excitation. A contained aisle's log has a rack-inlet column; every log meters the fan.
    Exit 2 when both are given or the variant is unknown or not for `family`.
    """
    if variant is not None and scene is not None:
        print("trendlog: give --scene or --variant, not both", file=sys.stderr)
        return 2
    try:
        if variant is not None:
            sc = variant_scene(variant, family)
        else:
            sc = load_scene(scene or get_family(family).scene)
    except (SpecError, SceneError) as exc:
        print(f"trendlog: {exc}", file=sys.stderr)
        return 2
    series = simulate_log(family, sc, server_units, days=days, seed=seed, site_days=site_days)
    path = write_log(series, out, seed=seed)
    print(f"wrote {path} and {path.with_suffix('.points.yaml')}")
    print("true mu: " + ", ".join(f"{k}={v:.4g}" for k, v in mu_of_scene(sc, server_units).as_dict().items()))
    return 0
