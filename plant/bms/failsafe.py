"""What a BMS does when it gets no answer from the service: the failsafe the integration guide asks for.

Each action response carries `valid_until` (epoch seconds). When a step gets no answer (the service is
unreachable, or the network is down), the BMS **holds the last setpoints until `valid_until`**, then runs
its **local fallback law** — the safety net's law (`plant.controllers.FallbackController`, the same law the
service falls back to), handed over bumplessly from the setpoints it held — and goes back to the service's
setpoints as soon as it answers again.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Literal

import numpy as np

from plant.controllers import FallbackController
from plant.spec import get_family
from policy_artefact.previous_action import previous_name

Source = Literal["service", "held", "local_fallback"]


class Failsafe:
    """The BMS-side state of one zone: the last answer and the local law behind it."""

    def __init__(self, family: str) -> None:
        self.spec = get_family(family)
        self.local = FallbackController(self.spec)
        self.last_setpoints: dict[str, float] | None = None
        self.valid_until: float | None = None
        self._local_running = False

    def answered(self, setpoints: Mapping[str, float], valid_until: float | None) -> None:
        """The service answered: its setpoints apply and hold until `valid_until`."""
        self.last_setpoints = {k: float(v) for k, v in setpoints.items()}
        self.valid_until = valid_until
        self._local_running = False

    def no_answer(
        self, now: float, observation: Mapping[str, float | None], psi: Mapping[str, float]
    ) -> tuple[dict[str, float], Source]:
        """Setpoints for a step without an answer at time `now`: held while valid, else the local law."""
        if self.last_setpoints is not None and self.valid_until is not None and now < self.valid_until:
            return dict(self.last_setpoints), "held"
        names = self.spec.action_names
        if not self._local_running:  # hand over from what runs now (cold start: the law's own start)
            # a supervisory zone's answer has no airflow: the loop's, read back, is what the fan runs at
            last = self.last_setpoints
            held = [last.get(n, observation.get(previous_name(n))) for n in names] if last is not None else []
            if held and all(v is not None for v in held):
                self.local.hand_over(np.array([held], dtype=np.float64))
            else:
                self.local.state = None
            self._local_running = True
        obs = np.array([[math.nan if observation.get(n) is None else float(observation[n])  # type: ignore[arg-type]
                         for n in self.spec.obs_names]])  # fmt: skip
        out = self.local.act_batch(obs, {k: np.array([float(v)]) for k, v in psi.items()})
        return dict(zip(names, map(float, out[0]), strict=True)), "local_fallback"
