"""The identification report as a file beside the calibrated scene: Markdown with two PNG plots (the IT
power model against the meter, and the 24-h free run of the held-out days), and the typed read-back of the
calibrated scene's ``identification`` section (what the site build puts into the artefact's manifest)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from plant.identify.fit import Identification
from plant.identify.parameters import MU_PARAMETERS, PlantMu
from plant.identify.quality import Extrapolation
from plant.identify.report import format_identification


@dataclass(frozen=True)
class Provenance:
    """The calibrated scene's ``identification`` section, typed."""

    source: str
    mu: dict[str, float]
    design_load_logged_kw: float
    extrapolated: list[Extrapolation]


def read_provenance(scene_path: str | Path) -> Provenance | None:
    """The ``identification`` section of a calibrated scene (None: not a calibrated scene)."""
    doc = yaml.safe_load(Path(scene_path).read_text())
    sec = doc.get("identification") if isinstance(doc, dict) else None
    if not isinstance(sec, dict):
        return None
    ex = [Extrapolation(str(e["parameter"]), str(e["quantity"]), float(e["low"]), float(e["high"]),
                        str(e.get("why", ""))) for e in sec.get("extrapolated") or []]  # fmt: skip
    load = sec.get("design_load_logged_kw")
    return Provenance(
        source=str(sec.get("source", "")),
        mu={k: float(v) for k, v in (sec.get("mu") or {}).items()},
        design_load_logged_kw=math.nan if load is None else float(load),
        extrapolated=ex,
    )


def _stamp(t: np.ndarray) -> np.ndarray:
    """Epoch seconds as UTC datetime64 (what matplotlib's date axis takes)."""
    return (np.asarray(t, dtype=np.float64) * 1e3).astype("datetime64[ms]")


def _save(fig: Any, ax: Any, stem: Path, suffix: str) -> str:
    """Legend, dates and layout, written beside the report as ``<stem><suffix>``; returns the file name."""
    import matplotlib.pyplot as plt

    ax.legend(loc="upper right")
    fig.autofmt_xdate()
    fig.tight_layout()
    path = stem.with_name(stem.name + suffix)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path.name


def _plots(ident: Identification, stem: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    if ident.holdout_traces:
        fig, ax = plt.subplots(figsize=(10, 3.5))
        for i, (t, meas, sim) in enumerate(ident.holdout_traces):
            ax.plot(_stamp(t), meas, color="0.3", lw=0.8, label="measured" if i == 0 else None)
            ax.plot(_stamp(t), sim, color="tab:blue", lw=1.0, label="free run (model)" if i == 0 else None)
        ax.set_ylabel("zone air, C")
        ax.set_title("held-out days: 24-h free run of the identified room from each day's first reading")
        names.append(_save(fig, ax, stem, ".freerun.png"))
    if ident.it_trace is not None:
        t, meas, pred = ident.it_trace
        fig, ax = plt.subplots(figsize=(10, 3.5))
        ax.plot(_stamp(t), meas, ".", ms=2, color="0.3", label="metered IT power")
        ax.plot(_stamp(t), pred, "-", lw=0.8, color="tab:orange", label="IT model")
        ax.set_ylabel("IT power, kW")
        ax.set_title("held-out days: the IT power model on the logged utilisation and server inlet")
        names.append(_save(fig, ax, stem, ".fit.png"))
    return names


def report_path(scene_path: Path) -> Path:
    return scene_path.with_name(scene_path.stem + ".report.md")


def write_report(ident: Identification, scene_path: Path, source: str, truth: PlantMu | None = None) -> Path:
    """Write ``<scene>.report.md`` and its PNGs beside `scene_path`; returns the Markdown path."""
    md = report_path(scene_path)
    stem = scene_path.with_name(scene_path.stem + ".report")
    pngs = _plots(ident, stem)
    lines = [
        f"# Identification of {Path(source).name}",
        "",
        f"Calibrated scene: `{scene_path.name}` (its `identification:` section repeats the marks below).",
        "",
        "```",
        format_identification(ident, truth),
        "```",
        "",
        "## Extrapolated parameters",
        "",
    ]
    if ident.extrapolated:
        lines += ["| parameter | rests on | logged range | why |", "|---|---|---|---|"]
        lines += [f"| {e.parameter} | {e.quantity} | {e.low:.4g}..{e.high:.4g} | {e.why} |"
                  for e in ident.extrapolated]  # fmt: skip
        lines += ["", "The site artefact's `mu_estimator` carries these marks; the online server-unit estimate "
                  "then uses only telemetry inside the logged range (docs/onboarding.md)."]  # fmt: skip
    else:
        lines.append("None: the log reaches where every parameter is stated.")
    units = {v.name: v.unit for v in MU_PARAMETERS}
    lines += ["", "## Parameters", "", "| parameter | estimate | unit |", "|---|---|---|"]
    lines += [f"| {k} | {v:.4g} | {units[k]} |" for k, v in ident.mu.as_dict().items()]
    lines += ["", "## Plots", ""] + [f"![{p}]({p})" for p in pngs]
    md.write_text("\n".join(lines) + "\n")
    return md
