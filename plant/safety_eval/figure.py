"""The safety-eval figure: worst step and 2-hour swing per variant and mode, with the bars of
:data:`plant.safety_eval.rows.BARS` drawn from it (one line per distinct bar, labelled with its modes)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from plant.safety_eval.rows import BARS, MODES, Row

BAR_STYLES = (("k", "--"), ("r", ":"))  # colour and line style of the first and second bar of a panel


def bar_lines(key: str) -> list[tuple[float, str]]:
    """(value, label) of each distinct bar on ``key`` ("worst" or "swing"), modes sharing one joined:
    ``[(0.5, "bar: fallback 0.5"), (0.8, "bar: policy/adversarial 0.8")]``."""
    by_value: dict[float, list[str]] = {}
    for mode, bar in BARS.items():
        value = getattr(bar, key)
        if value is not None:
            by_value.setdefault(value, []).append(mode)
    return [(v, f"bar: {'/'.join(modes)} {v:g}") for v, modes in by_value.items()]


def plot(rows: Sequence[Row], path: Path) -> None:
    """Worst step and 2-hour swing per variant and mode, with the bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    variants = list(dict.fromkeys(r.variant for r in rows))
    modes = [m for m in MODES if any(r.mode == m for r in rows)]
    x = np.arange(len(variants))
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5), sharex=True)
    for ax, key, title in (
        (axes[0], "worst", "worst step violation (C)"),
        (axes[1], "swing", "max 2-h swing after day 1 (C)"),
    ):
        for k, m in enumerate(modes):
            by = {r.variant: r.worst_step if key == "worst" else r.swing for r in rows if r.mode == m}
            ax.bar(x + (k - (len(modes) - 1) / 2) * 0.8 / len(modes), [by.get(v, np.nan) for v in variants],
                   0.8 / len(modes), label=m)  # fmt: skip
        for (value, label), (colour, style) in zip(bar_lines(key), BAR_STYLES, strict=False):
            ax.axhline(value, color=colour, ls=style, lw=0.8, label=label)
        ax.set_title(title)
        ax.set_xticks(x, variants, rotation=45, ha="right", fontsize=8)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
