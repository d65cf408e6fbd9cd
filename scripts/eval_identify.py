"""Per-variant identification table: 14 days of trend log under the PI + PRBS excitation -> `plant identify`.

    PYTHONPATH=$PWD python scripts/eval_identify.py --family a --split heldout

For each plant variant (plant/scenes/variants, when present; else the nominal scene only) the plant runs
`--days` days under the PI controller with the documented excitation (plant.identify.generate), the log
is written as a BMS would (F, W, %, gaps, noise), identified, and every mu parameter compared with the
variant's truth (plant.identify.parameters.mu_of_scene). Pass: error <= 10 % of the truth, or <= the
absolute floor where the truth is (near) zero (inlet sensitivity 0.3 %/K, idle fraction 0.03), or the
parameter marked extrapolated (``x``: the log does not reach where it is stated, plant.identify.quality);
24-h free-run zone-temperature RMSE <= 0.3 C on every held-out day. The log is what `plant trendlog`
writes (F, W, %, gaps, noise, a metered fan, a rack-inlet column on a contained aisle); `--site-days`
runs the first days under the controller alone. After the table: parameters on a bound, strong
correlations and the RMSE per operating mode, per variant.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from plant.identify.fit import FitOptions, identify
from plant.identify.generate import simulate_log, write_log
from plant.identify.parameters import MU_PARAMETERS, mu_of_scene
from plant.identify.trendlog import load_point_map, read_trend_log
from plant.scene import Scene, load_scene
from plant.spec import get_family

ABS_FLOOR = {"inlet_sensitivity": 0.3, "idle_fraction": 0.03}
SHORT = {"it_design_load": "D kW", "airflow_per_it_kw": "m/D", "thermal_capacity": "C MJ/K",
         "inlet_sensitivity": "s %/K", "idle_fraction": "idle"}  # fmt: skip


def scenes(family: str, split: str) -> list[tuple[str, bool, Scene]]:
    out: list[tuple[str, bool, Scene]] = []
    if split in ("all", "train"):
        out.append(("nominal", False, load_scene(get_family(family).scene)))
    try:
        from plant.variants import variants
    except ImportError:
        return out
    return out + [(v.name, v.heldout, v.scene()) for v in variants(split, family)]  # type: ignore[arg-type]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--family", default="a")
    ap.add_argument("--split", choices=("heldout", "train", "all"), default="all")
    ap.add_argument("--days", type=float, default=14.0)
    ap.add_argument("--server-units", type=float, default=120.0)
    ap.add_argument("--bootstrap", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--site-days", type=float, default=0.0, help="first days without the excitation")
    ap.add_argument("--variant", action="append", default=None, help="only these variants (repeatable)")
    args = ap.parse_args(argv)
    head = f"{'variant':<22} {'held':>4} " + " ".join(f"{SHORT[v.name]:>17}" for v in MU_PARAMETERS)
    head += f" {'RMSE mean/worst C':>18} {'ok':>3}"
    print(
        f"family {args.family}, {args.days:g} days per log (last 4 held out), {args.server_units:g} servers"
    )
    print("each mu cell: estimate (error vs truth: % or absolute where the truth is ~0)")
    print(head)
    print("-" * len(head))
    all_ok = True
    t0 = time.perf_counter()
    quality: list[str] = []
    for name, heldout, scene in scenes(args.family, args.split):
        if args.variant and name not in args.variant:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            series = simulate_log(args.family, scene, args.server_units, days=args.days, seed=args.seed,
                                  site_days=args.site_days)  # fmt: skip
            path = write_log(series, Path(tmp) / f"{name}.csv", seed=args.seed)
            log = read_trend_log(path, load_point_map(path.with_suffix(".points.yaml")))
            ident = identify(
                log, load_scene(get_family(args.family).scene), FitOptions(bootstrap=args.bootstrap)
            )
        truth, est = mu_of_scene(scene, args.server_units).as_dict(), ident.mu.as_dict()
        cells, ok = [], True
        for v in MU_PARAMETERS:
            t, x = truth[v.name], est[v.name]
            floor = ABS_FLOOR.get(v.name, 0.0)
            good = abs(x - t) <= max(0.10 * abs(t), floor)
            marked = ident.is_extrapolated(v.name)
            ok &= good or marked
            err = f"{100 * (x - t) / t:+.1f}%" if abs(t) > floor else f"{x - t:+.2f}"
            flag = "x" if marked else "" if good else "!" if ident.identified[v.name] else "n"
            cells.append(f"{x:>8.4g} ({err}){flag}".rjust(17))
        rmse = np.array(ident.holdout_rmse)
        ok &= bool(rmse.size) and float(rmse.max()) <= 0.3
        all_ok &= ok
        lag = " lag" if any("lags" in n for n in ident.notes) else ""
        print(f"{name:<22} {'yes' if heldout else 'no':>4} " + " ".join(cells)
              + f" {f'{rmse.mean():.3f}/{rmse.max():.3f}':>18} {'yes' if ok else 'NO':>3}{lag}")  # fmt: skip
        bounds = ", ".join(f"{b.name} {b.value:.4g} at {b.side} bound" for b in ident.on_bound) or "none"
        corr = ", ".join(f"{a}/{b} {c:+.2f}" for a, b, c in ident.correlated) or "none"
        modes = ", ".join(f"{m.mode} {m.rmse_mean:.3f}/{m.rmse_worst:.3f} C ({len(m.days)} d)"
                          for m in ident.modes)  # fmt: skip
        quality.append(f"{name}: on a bound: {bounds}; correlated: {corr}; per mode: {modes}")
    print("\n(x: marked extrapolated; !: outside the bar; n: outside the bar, reported not identifiable)")
    print("\nfit quality:")
    for q in quality:
        print("  " + q)
    print(f"\n{time.perf_counter() - t0:.0f} s wall; every row within the bar: {'yes' if all_ok else 'no'}")
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
