"""PNG figures from ``<out>/raw``: Fig. 7 (temperature error across setpoints and server units), Fig. 8
(40-day operation), Fig. 9 (hypernetwork vs CPN: MAE on unseen specs, loss curves), Fig. 11 (unified vs
piecewise reward: hypernetwork loss; reward evolution with and without boundary feedback)."""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from offline.evaluation import provenance


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_stamped(plt: Any, fig: Any, path: Path, stamp: str, dpi: int = 90) -> None:
    """Lay out, print the provenance stamp in the bottom margin (artefact versions and command), save and
    close: every evaluation figure (the transfer table's too) goes out through here."""
    if stamp:
        fig.tight_layout(rect=(0.0, 0.035, 1.0, 1.0))
        fig.text(0.005, 0.005, stamp, fontsize=6, color="0.3", ha="left", va="bottom", wrap=True)
    else:
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def _load(path: Path) -> Any:
    return json.loads(path.read_text()) if path.exists() else None


def fig7(data: dict[str, Any], path: Path, stamp: str = "") -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, dim, xl in zip(
        axes, ("temperature_setpoint", "server_units"), ("SLA setpoint (C)", "server units"), strict=True
    ):
        x = np.array(data["x"][dim])
        for m in data["methods"].values():
            y, e = np.array(m[dim]["mae"]), np.array(m[dim]["mae_std"])
            ax.errorbar(
                x, y, yerr=e, marker="o", ms=3, capsize=2, label=f"{m['label']} (mean {y.mean():.2f})"
            )
        ax.set_xlabel(xl)
        ax.set_ylabel("|T_zone - T_setpoint| (C), episode mean")
        ax.grid(alpha=0.3)
    axes[0].set_title("SLA generalisation (nominal servers)")
    axes[1].set_title("environment generalisation (nominal setpoint)")
    axes[1].legend(fontsize=7)
    fig.suptitle("Fig. 7 analogue, family (a): temperature error")
    save_stamped(plt, fig, path, stamp)


def daily_means(values: np.ndarray, steps_per_day: int = 96) -> tuple[np.ndarray, np.ndarray]:
    """Per-day means of a step series and the day edges [0, 1, ..., days]: day d's mean covers [d, d + 1)
    on the plot's day axis (the last day may be partial)."""
    days = int(np.ceil(len(values) / steps_per_day))
    means = np.array([values[d * steps_per_day : (d + 1) * steps_per_day].mean() for d in range(days)])
    return np.arange(days + 1, dtype=float), means


def fig8(data: dict[str, Any], path: Path, stamp: str = "") -> None:
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    t = np.arange(len(data["setpoint"])) / 96.0
    sp = np.array(data["setpoint"])
    axes[0].fill_between(t, sp - 1, sp + 1, color="0.85", label="SLA band")
    labels = {
        "dcopilot": "DCoPilot (regenerates)",
        "retrain": f"DRL, retraining window {data['window_days']:g} d",
    }
    for k, lab in labels.items():
        axes[0].plot(t, data[k]["temperature"], lw=0.6, label=f"{lab}")
        edges, daily = daily_means(np.array(data[k]["violation"]))
        axes[1].stairs(daily, edges, label=f"{lab}: mean {data[k]['mean_violation']:.3f} C")
    for ax in axes:
        for e in data["events"].values():
            ax.axvline(e / 96.0, color="k", ls=":", lw=0.8)
    axes[0].set_ylabel("zone air temperature (C)")
    axes[1].set_ylabel("daily mean violation (C)")
    axes[1].set_xlabel("day")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[1].legend(fontsize=7)
    fig.suptitle("Fig. 8 analogue, family (a): SLA 25 -> 23 C on day 14, 110 -> 145 servers on day 28")
    save_stamped(plt, fig, path, stamp)


def _curves(path: Path) -> list[dict[str, float]]:
    if not path.exists():
        return []
    with open(path) as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


def fig9(
    family: str,
    hyp_rows: Sequence[dict],
    cpn_rows: Sequence[dict],
    art_dir: Path | None,
    path: Path,
    stamp: str = "",
) -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    specs = sorted({r["spec"] for r in hyp_rows})
    h = [np.mean([r["temperature_mae"] for r in hyp_rows if r["spec"] == s]) for s in specs]
    c = [np.mean([r["temperature_mae"] for r in cpn_rows if r["spec"] == s]) for s in specs]
    x = np.arange(len(specs))
    axes[0].bar(x - 0.2, h, 0.4, label=f"hypernetwork (mean {np.mean(h):.3f} C)")
    axes[0].bar(x + 0.2, c, 0.4, label=f"CPN (mean {np.mean(c):.3f} C)")
    axes[0].set_xticks(
        x,
        [
            s.replace("server_units=", "n=")
            .replace("temperature_setpoint=", "T=")
            .replace("humidity_setpoint=", "RH=")
            for s in specs
        ],
        rotation=90,
        fontsize=6,
    )
    axes[0].set_ylabel("temperature MAE (C)")
    axes[0].set_title("held-out (interpolated, unseen) specs")
    axes[0].legend(fontsize=7)
    if art_dir is not None:
        for kind, style in (("hyper", "-"), ("cpn", "--")):
            rows = _curves(art_dir / f"curves_{kind}.csv")
            for seed in sorted({r["seed"] for r in rows}):
                rr = [r for r in rows if r["seed"] == seed]
                lab = "HyperNet" if kind == "hyper" else "CPN"
                axes[1].plot(
                    [r["epoch"] for r in rr],
                    [r["train_nll"] for r in rr],
                    style,
                    lw=0.8,
                    label=f"{lab} s{int(seed)} train",
                )
                axes[1].plot(
                    [r["epoch"] for r in rr],
                    [r["val_nll"] for r in rr],
                    style,
                    lw=1.6,
                    label=f"{lab} s{int(seed)} val",
                )
    ys = [np.asarray(ln.get_ydata(), dtype=float) for ln in axes[1].get_lines()]
    if ys:
        allv = np.concatenate(ys)
        axes[1].set_ylim(float(allv.min()) - 0.5, float(np.percentile(allv, 97)) + 0.5)
    axes[1].set_xlabel("epoch")
    axes[1].set_ylabel("Gaussian NLL")
    axes[1].set_title("distillation loss (artefact curves)")
    axes[1].legend(fontsize=6)
    fig.suptitle(f"Fig. 9 analogue, family ({family}): hypernetwork vs CPN")
    save_stamped(plt, fig, path, stamp)


def fig11(data: dict[str, Any], committed: Path | None, path: Path, stamp: str = "") -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for key, lab, st in (
        ("unified_curves", "unified form (small build)", "-"),
        ("piecewise_curves", "piecewise forms (small build)", "--"),
    ):
        rows = [r for r in (data.get(key) or []) if r.get("round", 0) == 0]  # distillation before DAgger
        if rows:
            axes[0].plot([r["epoch"] for r in rows], [r["train_nll"] for r in rows], st, label=f"{lab} train")
            axes[0].plot(
                [r["epoch"] for r in rows], [r["val_nll"] for r in rows], st, alpha=0.6, label=f"{lab} val"
            )
    if committed is not None:
        rows = [
            r for r in _curves(committed / "curves_hyper.csv") if r["seed"] == 0 and r.get("round", 0) == 0
        ]
        if rows:
            axes[0].plot(
                [r["epoch"] for r in rows],
                [r["train_nll"] for r in rows],
                ":",
                label="committed artefact train",
            )
    ys = [ln.get_ydata() for ln in axes[0].get_lines()]
    if ys:
        allv = np.concatenate([np.asarray(y, dtype=float) for y in ys])
        axes[0].set_ylim(float(allv.min()) - 0.5, float(np.percentile(allv, 98)) + 0.5)
    axes[0].set_xlabel("epoch (before DAgger)")
    axes[0].set_ylabel("hypernetwork NLL")
    axes[0].set_title("unified vs piecewise reward")
    axes[0].legend(fontsize=7)
    evo = data["evolution"]
    for key, lab in (
        ("boundary", "with boundary feedback"),
        ("interior", "w/o boundary (own interior specs)"),
        ("interior_on_boundary", "w/o boundary, re-scored on boundary"),
    ):
        runs = evo.get(key) or []
        if not runs:
            continue
        n = min(len(r["curve"]) for r in runs)
        if n == 0:
            continue
        it = np.arange(1, n + 1)
        for ax, metric in ((axes[1], "objective"), (axes[2], "violation")):
            y = np.array([[c[metric] for c in r["curve"][:n]] for r in runs])
            ax.errorbar(
                it, y.mean(0), yerr=y.std(0), marker="o", capsize=3, label=f"{lab} ({len(runs)} seeds)"
            )
    axes[1].set_title("objective of the best candidate")
    axes[2].set_title("violation of the best candidate (C)")
    for ax in axes[1:]:
        ax.set_xlabel("reward-evolution iteration")
        ax.legend(fontsize=7)
    fig.suptitle("Fig. 11 analogue, family (a)")
    save_stamped(plt, fig, path, stamp)


def fig10(data: dict[str, Any], path: Path, stamp: str = "") -> None:
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True)
    for m in data["methods"].values():
        t = np.arange(len(m["temperature"])) * 0.25
        lab = f"{m['label']} (viol {m['mean_violation']:.3f} C, HVAC {m['hvac_energy']:.0f} kWh)"
        axes[0].plot(t, m["it_power"], lw=0.9, label=lab)
        axes[1].plot(t, m["total_power"], lw=0.9, label=lab)
        axes[2].plot(t, m["temperature"], lw=0.9, label=lab)
    axes[2].axhspan(21.0, 23.0, color="0.9", zorder=0)
    for ax in axes:
        for j in range(1, len(data["servers"])):
            ax.axvline(j * data["segment_steps"] * 0.25, color="k", ls=":", lw=0.8)
    axes[0].set_ylabel("IT power (kW)")
    axes[1].set_ylabel("IT + HVAC power (kW)")
    axes[2].set_ylabel("zone air temperature (C)")
    axes[2].set_xlabel("hour")
    axes[2].legend(fontsize=7)
    servers = " -> ".join(f"{s:g}" for s in data["servers"])
    fig.suptitle(f"Fig. 10 analogue, family (a), zero-shot: servers {servers}, SLA 22 C")
    save_stamped(plt, fig, path, stamp)


def write_all(out: Path, command: str = "") -> list[str]:
    """Every figure whose data is under ``<out>/raw``, each stamped with its artefacts and the command
    (``command``: the run writing them; else the one ``run.json`` names)."""
    written = []
    raw = out / "raw"
    prov = provenance.read(out, command)
    stamp_a = prov.figure_text(["a"])
    d7 = _load(raw / "a" / "fig7.json")
    if d7 and d7.get("methods"):
        fig7(d7, out / "fig7_temperature_error.png", stamp_a)
        written.append("fig7_temperature_error.png")
    d8 = _load(raw / "a" / "fig8.json")
    if d8:
        fig8(d8, out / "fig8_40_day_operation.png", stamp_a)
        written.append("fig8_40_day_operation.png")
    d10 = _load(raw / "a" / "fig10.json")
    if d10 and d10.get("methods"):
        fig10(d10, out / "fig10_zero_shot_server_changes.png", stamp_a)
        written.append("fig10_zero_shot_server_changes.png")
    for fdir in sorted(raw.glob("*")):
        h, c = _load(fdir / "dcopilot.json"), _load(fdir / "cpn.json")
        if h and c:
            art = Path(h["info"]["artefact"]) if h["info"].get("artefact") else None
            fig9(
                fdir.name,
                h["rows"],
                c["rows"],
                art,
                out / f"fig9_hyper_vs_cpn_{fdir.name}.png",
                prov.figure_text([fdir.name]),
            )
            written.append(f"fig9_hyper_vs_cpn_{fdir.name}.png")
        d11 = _load(fdir / "fig11.json")
        if d11:
            art = Path(h["info"]["artefact"]) if h and h["info"].get("artefact") else None
            fig11(d11, art, out / f"fig11_reward_forms_{fdir.name}.png", prov.figure_text([fdir.name]))
            written.append(f"fig11_reward_forms_{fdir.name}.png")
    return written
