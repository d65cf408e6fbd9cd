"""The fallback law's hand-over from a policy that ran the zone hot (plant/handover.py)."""

from __future__ import annotations

import pytest

from plant.handover import AFTER_STEPS, RETURN_STEPS, main, run
from plant.safety_eval import cases
from policy_artefact.fallback_law import FallbackTuning


@pytest.mark.parametrize("variant", ["z2-airflow-low-sensors", "z1-combined"])
def test_handover_does_not_carry_the_zone_through_the_band(variant: str) -> None:
    """Lagged sensors: the law brings a zone handed off hot back without leaving the band's cold edge by more
    than 0.15 C, and gives it back within the run; keeping the airflow ramp's extra cooling uncompensated
    from the target up (the law before cooling_fade_start_c) overshot 0.33 C on the first plant at full
    airflow, 0.23 C with the regulated airflow at the old target (0.25 C below the setpoint); 0.0 now."""
    case = cases([variant])[0]
    r = run(case)
    assert r.scenes >= 6, r
    assert r.worst_below_c <= 0.15, r
    assert RETURN_STEPS <= r.return_steps_mean < AFTER_STEPS, r
    if variant == "z2-airflow-low-sensors":
        old = run(case, FallbackTuning(cooling_fade_start_c=0.0, target_offset_c=0.25))
        assert old.worst_below_c > r.worst_below_c + 0.1, (old, r)


def test_handover_cli_prints_the_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--variant", "z1-heavy"]) == 0
    out = capsys.readouterr().out
    assert "z1-heavy" in out and "below C" in out
