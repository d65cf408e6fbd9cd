"""The zone's IT-load model in one zone's floats: the coming step's IT power over the last one's, from a
discounted least-squares line of IT power against the utilisation that scheduled it (the prior idle share
until the utilisation has varied enough). The fallback law's feedforward and the safety layer's envelope
both predict the coil temperature rise of the coming step with it.

Timing (the plant and a BMS alike): the utilisation read at a step is the load of the step that starts
then; the IT power read at it was drawn during the step that just ended, at the utilisation read one step
earlier (``u_old``). :func:`update_fit` takes that pair; :func:`load_ratio` predicts ``u_now`` over ``u_old``.
"""

from __future__ import annotations

from policy_artefact.float_ops import clip_float
from policy_artefact.float_ops import finite as _fin
from policy_artefact.float_ops import np_max as _max

Fit = list[float]  # discounted sums [n, sum u, sum P, sum u^2, sum u P]


def update_fit(fit: Fit | None, u_old: float, power: float | None, memory: float) -> Fit | None:
    """The fit with the pair (``u_old``, ``power``) added and the older pairs discounted by ``memory``;
    unchanged without a power reading (started at zero with one; a non-finite pair adds nothing)."""
    if power is None:
        return fit
    fit = [0.0] * 5 if fit is None else fit
    if _fin(power) and _fin(u_old):
        row = (1.0, u_old, power, u_old * u_old, u_old * power)
        fit = [memory * f + r for f, r in zip(fit, row, strict=True)]
    return fit


def load_ratio(fit: Fit | None, u_now: float, u_old: float, idle_share: float) -> float:
    """Predicted IT power of the coming step (utilisation ``u_now``) over the last one (``u_old``): the
    fitted line where the utilisation has varied enough (clipped to [0.5, 2]), else the idle-share prior."""
    phi = idle_share
    prior = (phi + (1 - phi) * u_now) / _max(phi + (1 - phi) * u_old, 1e-6)
    if fit is None:
        return prior
    n, su, sp, suu, sup = fit
    if not n > 8:
        return prior
    mu, mp = su / n, sp / n
    var = suu / n - mu * mu
    if not var > 4e-4:
        return prior
    b = (sup / n - mu * mp) / var
    a = mp - b * mu
    den = a + b * u_old
    if not den > 0:
        return prior
    fitted = (a + b * u_now) / den
    return clip_float(fitted, 0.5, 2.0) if _fin(fitted) else prior
