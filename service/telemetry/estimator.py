"""The mu estimator: installed server units from IT power and utilisation (ratio-of-sums).

The artefact's ``mu_estimator`` (``kind: linear_power``) states the server power model
``P_IT = n (P_idle + (P_peak - P_idle) u)``. Over a sliding window of sample time the service estimates

    n_hat = sum_i P_IT,i / sum_i (P_idle + (P_peak - P_idle) u_i)

the least-squares-optimal ratio estimator for multiplicative noise, exact for noise-free samples and
computable from per-bucket sums (which is all the registry stores). The window is
``DCOPILOT_MU_WINDOW_MINUTES``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any


class PowerModel:
    def __init__(self, idle_kw_per_unit: float, peak_kw_per_unit: float) -> None:
        self.idle, self.delta = float(idle_kw_per_unit), float(peak_kw_per_unit) - float(idle_kw_per_unit)

    @classmethod
    def from_manifest(cls, section: Mapping[str, Any] | None) -> PowerModel | None:
        if not section or section.get("kind") != "linear_power":
            return None
        return cls(section["idle_kw_per_unit"], section["peak_kw_per_unit"])

    def per_unit_kw(self, utilisation: float) -> float:
        return self.idle + self.delta * utilisation


def window_estimate(
    buckets: Iterable[tuple[float, float, float]], t_end: float, window_s: float
) -> float | None:
    """``buckets``: (bucket_start, it_power_sum, per_unit_power_sum); buckets starting in
    [t_end - window, t_end) count."""
    p = d = 0.0
    for start, p_sum, d_sum in buckets:
        if t_end - window_s <= start < t_end:
            p += p_sum
            d += d_sum
    return p / d if d > 1e-9 else None
