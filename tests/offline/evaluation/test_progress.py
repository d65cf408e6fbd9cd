"""The evaluation's progress lines: elapsed time and a time-left estimate scaled by the measured pace."""

from __future__ import annotations

from offline.evaluation.progress import Progress


def test_time_left_follows_the_measured_pace() -> None:
    now = [0.0]
    lines: list[str] = []
    p = Progress(
        [("a", "pid"), ("a", "maml"), ("b", "maml")],
        log=lines.append,
        estimate_s={"pid": 10.0, "maml": 100.0},
        clock=lambda: now[0],
    )
    assert p.estimate() == 210.0 and "3 stages, about 0:03:30" in lines[0]
    now[0] = 20.0  # the first stage took twice its estimate: the rest is expected twice as slow
    p.done("a", "pid", "20 s")
    assert p.estimate() == 400.0
    assert lines[-1] == "[1/3] a pid 20 s: elapsed 0:00:20, about 0:06:40 left"
    now[0] = 70.0  # then faster than estimated: 70 s for 110 s of estimates
    p.done("a", "maml")
    assert abs(p.estimate() - 100.0 * 70.0 / 110.0) < 1e-9
    p.done("a", "maml")  # a stage reported twice counts once
    assert lines[-1].startswith("[2/3]")


def test_one_outlier_cannot_swing_the_estimate_without_bound() -> None:
    now = [0.0]
    p = Progress(
        [("a", "pid"), ("a", "mpc")],
        log=lambda _: None,
        estimate_s={"pid": 10.0, "mpc": 100.0},
        clock=lambda: now[0],
    )
    now[0] = 10_000.0  # a stage 1000x its estimate (a machine paused): the scale stops at 5x
    p.done("a", "pid")
    assert p.estimate() == 500.0
