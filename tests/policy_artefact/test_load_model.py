"""The IT-load model the fallback law and the envelope share: prior until the utilisation varies, then the
fitted line."""

from __future__ import annotations

import math

import pytest

from policy_artefact.load_model import load_ratio, update_fit


def test_the_prior_until_the_utilisation_has_varied() -> None:
    assert load_ratio(None, 0.5, 1.0, 0.3) == pytest.approx(0.65)
    fit = None
    for _ in range(20):  # constant utilisation: no slope to fit, the prior holds
        fit = update_fit(fit, 0.6, 100.0, 0.97)
    assert load_ratio(fit, 0.3, 0.6, 0.3) == pytest.approx((0.3 + 0.7 * 0.3) / (0.3 + 0.7 * 0.6))
    assert update_fit(fit, 0.6, None, 0.97) is fit  # no IT power reading: nothing learnt


def test_the_fitted_line_predicts_a_site_with_another_idle_floor() -> None:
    """P = 40 + 80 u (an idle floor of a third): 1.0 -> 0.5 is 80 / 120 of the power, not the prior's 0.65."""
    fit = None
    for k in range(40):
        u = 0.5 + 0.5 * math.sin(k / 3.0) ** 2
        fit = update_fit(fit, u, 40.0 + 80.0 * u, 0.97)
    assert load_ratio(fit, 0.5, 1.0, 0.3) == pytest.approx(80.0 / 120.0, rel=1e-9)
    assert load_ratio(fit, 1.0, 0.5, 0.3) == pytest.approx(120.0 / 80.0, rel=1e-9)
    assert load_ratio(update_fit(fit, 0.7, float("nan"), 0.97), 0.5, 1.0, 0.3) == pytest.approx(80 / 120)
