"""Plant test fixtures: a constant-workload scene for analytic checks."""

from __future__ import annotations

import pytest

from plant.workload import WorkloadConfig


@pytest.fixture
def flat_workload() -> WorkloadConfig:
    """Constant 60 % utilisation: no diurnal swing, bursts or noise."""
    return WorkloadConfig(
        base_low=0.6,
        base_high=0.6,
        diurnal_amplitude_low=0.0,
        diurnal_amplitude_high=0.0,
        weekend_drop=0.0,
        burst_rate_per_hour=0.0,
        noise_std=0.0,
    )
