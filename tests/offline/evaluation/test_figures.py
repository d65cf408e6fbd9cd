"""Fig. 8's daily violation sits on the day it happened (it was drawn one day late)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from offline.evaluation.figures import daily_means, fig8


def test_daily_means_cover_their_own_day() -> None:
    v = np.zeros(3 * 96)
    v[96:192] = 2.0  # a violation on day 1 only
    edges, means = daily_means(v)
    assert edges.tolist() == [0.0, 1.0, 2.0, 3.0]
    assert means.tolist() == [0.0, 2.0, 0.0]


def test_fig8_draws_the_violation_on_its_day(tmp_path: Path, monkeypatch) -> None:
    import matplotlib.pyplot as plt

    n = 4 * 96
    v = np.zeros(n)
    v[2 * 96 : 3 * 96] = 1.5  # day 2
    series = {"temperature": [24.0] * n, "violation": v.tolist(), "mean_violation": float(v.mean())}
    data = {"setpoint": [24.0] * n, "window_days": 3, "dcopilot": series, "retrain": series, "events": {}}
    drawn = []
    monkeypatch.setattr(plt, "close", lambda fig: drawn.append(fig))
    fig8(json.loads(json.dumps(data)), tmp_path / "fig8.png")
    (fig,) = drawn
    steps = [p for p in fig.axes[1].patches if type(p).__name__ == "StepPatch"]
    assert steps
    for p in steps:
        vals, edges, _ = p.get_data()
        assert edges[int(np.argmax(vals))] == 2.0 and edges[int(np.argmax(vals)) + 1] == 3.0
    assert (tmp_path / "fig8.png").stat().st_size > 0
    monkeypatch.undo()
    plt.close("all")


def test_a_figure_names_its_artefact_and_command(tmp_path: Path, monkeypatch) -> None:
    """The provenance stamp is drawn into the figure itself (a PNG copied elsewhere still says where it
    came from); without one the figure has no such text."""
    import matplotlib.pyplot as plt

    n = 96
    series = {"temperature": [24.0] * n, "violation": [0.0] * n, "mean_violation": 0.0}
    data = {"setpoint": [24.0] * n, "window_days": 3, "dcopilot": series, "retrain": series, "events": {}}
    drawn = []
    monkeypatch.setattr(plt, "close", lambda fig: drawn.append(fig))
    stamp = "artefacts a-20261223T211949Z (95add8dcfaf8); made by python -m offline evaluate --all"
    fig8(data, tmp_path / "stamped.png", stamp)
    fig8(data, tmp_path / "plain.png")
    stamped, plain = ([t.get_text() for t in f.texts] for f in drawn)
    assert stamp in stamped and not any("artefact" in t for t in plain)
    monkeypatch.undo()
    plt.close("all")
