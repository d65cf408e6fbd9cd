"""Which setpoints a zone's BMS writes: every action of the family (direct) or the site's loop kept.

**direct** (the default): the response's ``setpoints`` are the family's actions, the airflow fraction
included, each held by the BMS for the 15-minute step.

**supervisory**: the site's own fan/VAV loop keeps the CRAC fan (it answers a load step within seconds,
which a raw airflow held for 15 minutes cannot in a room that responds in a minute). The service writes
the supply-air setpoint (and the family's other actions) and, instead of the airflow fraction, the
temperature setpoint of that loop:

- ``loop_setpoint`` (C): the SLA's temperature setpoint while the policy serves; the fallback law's own
  target (setpoint - ``DCOPILOT_FALLBACK_TARGET_OFFSET_C``, 0.3 C above the setpoint by default) while the
  fallback serves, so the loop and the law drive the zone to one temperature instead of fighting (a loop
  held at the setpoint under a law aiming 0.3 C above it ran the fan up: +27 % HVAC energy on the
  supervisory held-out room, docs/plant.md). Absent without an active spec (no SLA): the loop keeps the
  BMS's own setpoint.
- Where the policy observes its previous airflow (``previous_airflow_fraction``, families a-e), the
  airflow the loop achieved is an input the service cannot know: the BMS must send it read back on every step (a key missing from the observation is a 422 naming it; a
  null is a failed reading, handled by ``on_invalid`` like any other). The service never fills it in from
  its own (unwritten) airflow.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from policy_artefact import Artefact
from service.actions.safety.constants import ArtefactConstants
from service.errors import InvalidInputError

LOOP_SETPOINT = "loop_setpoint"


@dataclass(frozen=True)
class Supervisory:
    """A supervisory zone's artefact: the airflow action it does not write and the read-back it needs."""

    airflow: str  # the family's airflow action
    readback: str | None  # its previous-action observation (the loop's achieved airflow), if it has one
    setpoint: str  # the psi temperature setpoint the loop holds
    measured: frozenset[str]  # observations only the BMS can give (never filled in: the read-back)

    @classmethod
    def of(cls, art: Artefact) -> Supervisory:
        """The artefact's airflow action and read-back; ValueError (with the reason) if it has none."""
        roles = ArtefactConstants.of(art).roles
        airflow = roles.get("airflow")
        if airflow is None or airflow not in art.action_names:
            raise ValueError(f"family {art.family!r} has no airflow action for a site loop to keep")
        readback = next((o for o, a in art.previous_actions.items() if a == airflow), None)
        measured = frozenset() if readback is None else frozenset({readback})
        return cls(airflow, readback, roles["temperature_setpoint"], measured)

    def check_request(self, observation: dict[str, float | None]) -> None:
        """The read-back is required where the policy observes it (absent: 422 naming it; null is a failed
        reading, left to on_invalid)."""
        if self.readback is not None and self.readback not in observation:
            raise InvalidInputError(
                f"this zone is supervisory: its site loop sets the airflow, so send the airflow fraction it "
                f"achieved (read back from the BMS, 0..1) as observation.{self.readback} on every step",
                f"observation.{self.readback}",
            )

    def loop_setpoint(self, psi: Mapping[str, float], controller: str, law_offset_c: float) -> float | None:
        """C the site loop should hold: the SLA setpoint (policy), the fallback law's target, setpoint -
        ``law_offset_c`` (fallback); None without an SLA setpoint (no active spec)."""
        sla = psi.get(self.setpoint)
        if sla is None:
            return None
        return float(sla) - (law_offset_c if controller == "fallback" else 0.0)

    def written(self, setpoints: dict[str, float], loop_setpoint: float | None) -> dict[str, float]:
        """The setpoints the BMS writes: the family's without the airflow, with the loop's setpoint."""
        out = {k: v for k, v in setpoints.items() if k != self.airflow}
        if loop_setpoint is not None:
            out[LOOP_SETPOINT] = loop_setpoint
        return out
