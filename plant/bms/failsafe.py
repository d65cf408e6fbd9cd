"""What a BMS does when it gets no answer from the service: the failsafe the integration guide asks for.

Each action response carries `valid_until` (epoch seconds). When a step gets no answer (the service is
unreachable, or the network is down), the BMS **holds the last setpoints until `valid_until`**, then runs
its **local fallback law** (`plant.controllers`' PI loop on zone temperature with the family's fixed
airflow and water-side setpoints), and goes back to the service's setpoints as soon as it answers again.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

from plant.controllers import PIController

Source = Literal["service", "held", "local_fallback"]


@dataclass
class Failsafe:
    """The BMS-side state of one zone: the last answer and the local controller behind it."""

    family: str
    last_setpoints: dict[str, float] | None = None
    valid_until: float | None = None
    local: PIController = field(init=False)

    def __post_init__(self) -> None:
        self.local = PIController.for_family(self.family)

    def answered(self, setpoints: Mapping[str, float], valid_until: float | None) -> None:
        """The service answered: its setpoints apply and hold until `valid_until`."""
        self.last_setpoints = {k: float(v) for k, v in setpoints.items()}
        self.valid_until = valid_until
        self.local.reset()  # a later hand-over to the local law starts from a clean integral

    def no_answer(
        self, now: float, observation: Mapping[str, float | None], psi: Mapping[str, float]
    ) -> tuple[dict[str, float], Source]:
        """Setpoints for a step without an answer at time `now`: held while valid, else the local law."""
        held = self.last_setpoints is not None and self.valid_until is not None and now < self.valid_until
        if held:
            assert self.last_setpoints is not None
            return dict(self.last_setpoints), "held"
        readings = {k: v for k, v in observation.items() if v is not None}
        # a failed zone sensor: the loop runs open at its nominal point (error 0)
        readings.setdefault("zone_air_temperature", float(psi["temperature_setpoint"]))
        return self.local.act(readings, psi), "local_fallback"
