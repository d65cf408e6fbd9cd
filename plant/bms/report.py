"""The demo's report folder: raw step log (CSV), per-phase summary (CSV), plots (PNG) and an HTML page."""

from __future__ import annotations

import csv
import html
import itertools
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from plant.bms.emulator import RunResult
from plant.bms.summary import COLUMNS, GLOSSARY, format_run_info

COLOURS = {"dcopilot": "tab:blue", "retrain": "tab:red"}


def write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def _zone_rows(result: RunResult, zone_id: str) -> list[dict[str, Any]]:
    """The rows of the scenario's zone `zone_id` (whatever the run mode named it at the service)."""
    return [r for r in result.rows if r["scenario_zone"] == zone_id]


def _series(result: RunResult, zone_id: str, key: str) -> tuple[np.ndarray, np.ndarray]:
    rows = _zone_rows(result, zone_id)
    return np.array([r["day"] for r in rows]), np.array([float(r[key]) for r in rows])


def _daily(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    days = np.floor(x).astype(int)
    keys = np.unique(days)
    return keys + 0.5, np.array([y[days == d].mean() for d in keys])


def plot(results: Sequence[RunResult], out: Path) -> list[Path]:
    """One figure per zone with four panels (temperature vs band, violation, PUE/WUE, policy revisions)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    sc = results[0].scenario
    for z in sc.zones:
        fig, ax = plt.subplots(4, 1, figsize=(12, 11), sharex=True)
        for res in results:
            c = COLOURS.get(res.mode, "tab:green")
            x, t = _series(res, z.id, "zone_air_temperature")
            ax[0].plot(x, t, lw=0.6, color=c, label=f"zone temperature ({res.mode})")
            xv, v = _series(res, z.id, "temperature_violation")
            ax[1].plot(*_daily(xv, v), color=c, marker=".", label=f"daily mean violation ({res.mode})")
            key = "wue" if z.family == "d" else "pue"
            xp, p = _series(res, z.id, key)
            ax[2].plot(*_daily(xp, p), color=c, marker=".", label=f"daily mean {key.upper()} ({res.mode})")
            rows = _zone_rows(res, z.id)
            ids = [r["active_policy_id"] for r in rows]
            rev = np.cumsum([0] + [int(a != b) for a, b in itertools.pairwise(ids)])
            ax[3].step(
                [r["day"] for r in rows], rev, where="post", color=c, label=f"policy revisions ({res.mode})"
            )
            faults = [r["day"] for r in rows if r["fallback"]]
            if faults:
                ax[0].plot(
                    faults,
                    [ax[0].get_ylim()[0]] * len(faults),
                    "|",
                    color=c,
                    ms=8,
                    label=f"fallback ({res.mode})",
                )
        lo_x, lo = _series(results[0], z.id, "band_low")
        _, hi = _series(results[0], z.id, "band_high")
        ax[0].fill_between(lo_x, lo, hi, color="tab:green", alpha=0.15, step="post", label="SLA band")
        for ev in sc.events:
            if ev.zone in (z.id, None):
                for a in ax:
                    a.axvline(ev.day, color="k", ls="--", lw=0.8)
                ax[0].annotate(ev.type.replace("_", " "), (ev.day, ax[0].get_ylim()[1]), fontsize=8, rotation=90,
                               va="top", ha="right")  # fmt: skip
        ax[0].set_ylabel("C")
        ax[1].set_ylabel("violation C")
        ax[2].set_ylabel("WUE L/kWh" if z.family == "d" else "PUE")
        ax[3].set_ylabel("revisions")
        ax[3].set_xlabel("simulated day")
        for a in ax:  # legends beside the panels, never over the data
            a.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
            a.grid(alpha=0.3)
        fig.suptitle(f"{sc.name}: zone {z.id} (family {z.family})")
        fig.tight_layout()
        path = out / f"zone_{z.id}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths


def write_report(
    results: Sequence[RunResult], phase_rows: Sequence[dict[str, Any]], out: Path, info: dict[str, Any]
) -> Path:
    """Write steps.csv, phases.csv, events.csv, run.json, PNGs and index.html into `out`; returns the HTML
    path. `info` is `summary.run_info` (date, scenario, artefact versions)."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "steps.csv", [r for res in results for r in res.rows])
    write_csv(out / "phases.csv", phase_rows)
    events = [
        {"mode": res.mode, "day": rec.event.day, "event": rec.event.label(), "policy_before": rec.policy_before,
         "policy_after": rec.new_policy, "latency_h": rec.sim_latency_h, "latency_wall_s": rec.wall_latency_s}
        for res in results for rec in res.events
    ]  # fmt: skip
    write_csv(out / "events.csv", events)
    (out / "run.json").write_text(json.dumps(info, indent=1) + "\n")
    pngs = plot(results, out)
    sc = results[0].scenario
    head = "".join(f"<th>{html.escape(h)}</th>" for _, h, _, _ in COLUMNS)
    body = "".join(
        "<tr>" + "".join(f"<td>{'-' if r.get(k) is None else html.escape(f.format(r[k]))}</td>" for k, _, _, f in COLUMNS) + "</tr>"
        for r in phase_rows
    )  # fmt: skip
    runs = "".join(
        f"<li>{html.escape(res.mode)}: {len(res.rows)} zone-steps in {res.wall_s:.1f} s wall, "
        f"{res.retries} retried requests, {res.outage_s:.1f} s of service outage ridden out</li>"
        for res in results
    )
    glossary = "".join(
        f"<dt><b>{html.escape(h)}</b></dt><dd>{html.escape(GLOSSARY[h])}</dd>" for _, h, _, _ in COLUMNS
    )
    imgs = "".join(f'<p><img src="{p.name}" style="max-width:100%"></p>' for p in pngs)
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>DCoPilot demo: {html.escape(sc.name)}</title>
<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;
padding:2px 6px;font-size:12px}}</style></head><body>
<h1>DCoPilot closed-loop demo: {html.escape(sc.name)}</h1><p>{html.escape(sc.description)}</p>
<p>{html.escape(format_run_info(info))}</p>
<ul>{runs}</ul><h2>Phases</h2><table><tr>{head}</tr>{body}</table>
<h3>Columns</h3><dl>{glossary}</dl>
<p>Raw data: <a href="steps.csv">steps.csv</a>, <a href="phases.csv">phases.csv</a>,
<a href="events.csv">events.csv</a>, <a href="run.json">run.json</a>.</p><h2>Plots</h2>{imgs}
</body></html>"""
    path = out / "index.html"
    path.write_text(page)
    return path
