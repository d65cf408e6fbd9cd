"""Reward interface of the plant and a reference reward per family objective.

A reward function takes dicts of per-scene arrays in physical units — observations, actions, metrics and psi —
and returns one reward per scene. The offline pipeline compiles evolved reward forms to this signature.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from plant.spec import FamilySpec

Arrays = dict[str, np.ndarray]
RewardFn = Callable[[Arrays, Arrays, Arrays, Arrays], np.ndarray]


def reference_reward(spec: FamilySpec) -> RewardFn:
    """Hand-written reward: SLA band penalties plus the family's normalised objective.

    Used when no evolved reward form is given (tests, quick experiments); the offline pipeline replaces it.
    """
    objective = spec.objective

    def reward(obs: Arrays, action: Arrays, metrics: Arrays, psi: Arrays) -> np.ndarray:
        r = -10.0 * metrics["temperature_violation"] - 0.5 * metrics["humidity_violation"]
        if objective in ("energy", "energy+water"):
            r = r - metrics["hvac_power"] / 50.0
        if objective in ("water", "energy+water"):
            r = r - metrics["water"] / 50.0
        return r

    return reward
