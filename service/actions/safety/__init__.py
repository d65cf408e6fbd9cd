"""The safety layer: ordered guards between a generated policy and the plant (see :mod:`.layer`).

Per step and zone, in this order (:data:`GUARDS`), each guard a module with its own small state:

1. **observation** (:mod:`.observation`, stateless): unknown names raise; missing, non-finite or
   out-of-range readings put the fallback in charge for that step.
2. **clock** (:mod:`.clock`): a stale timestamp does too (server or zone clock; a slipped zone clock
   re-anchors).
3. **hand-off** (:mod:`.handoff`): outside the SLA band past the margin on N consecutive steps (at once
   past the larger one) -> the fallback, back to the policy after M steps inside with margin.
4. **distrust** (:mod:`.distrust`): after a full window, the zone out of band on more than
   ``distrust_share`` of the steps the policy served -> the fallback until the policy is retried on
   probation (a set time, doubled per failed probation), an operator re-enables it or a new spec
   revision is activated.
5. **no_policy** and 6. **controller** (:mod:`.controller`): with any reason above the fallback law
   (:mod:`policy_artefact.fallback_law`, the emulator's code) acts from the setpoints last applied
   (bumpless), else the policy.
7. **rate_limit** (:mod:`.rate_limit`): clamp to the actuator bounds; the policy's setpoints also rate
   limited.
8. **envelope** (:mod:`.envelope`, :mod:`.coil`): the policy may not make a move the measured coil rise
   predicts would take the zone past ``envelope_margin_c`` inside its band edge.

Names come from the artefact (:class:`ArtefactConstants`: ``control_roles``, defaults in the contract),
targets from the zone's psi and the manifest's SLA bands; nothing here names a family's variables. The
words (controller, fallback reasons, override kinds) are the StrEnums of :mod:`.vocabulary`.
"""

from service.actions.safety.clock import REANCHOR_STEPS, RECENT_STEPS, ClockState
from service.actions.safety.constants import ArtefactConstants
from service.actions.safety.envelope import COIL_SHORT_C, SUPPLY_HEADROOM_C
from service.actions.safety.layer import GUARDS, Decision, Guard, SafetyLayer, ZoneSafety
from service.actions.safety.observation import check_observation, check_readings
from service.actions.safety.rate_limit import clamp_and_limit
from service.actions.safety.step import Band, ObservationCheck, StepInputs, Verdict
from service.actions.safety.vocabulary import SLA_REASONS, Controller, FallbackReason, OverrideKind

__all__ = [
    "COIL_SHORT_C",
    "GUARDS",
    "REANCHOR_STEPS",
    "RECENT_STEPS",
    "SLA_REASONS",
    "SUPPLY_HEADROOM_C",
    "ArtefactConstants",
    "Band",
    "ClockState",
    "Controller",
    "Decision",
    "FallbackReason",
    "Guard",
    "ObservationCheck",
    "OverrideKind",
    "SafetyLayer",
    "StepInputs",
    "Verdict",
    "ZoneSafety",
    "check_observation",
    "check_readings",
    "clamp_and_limit",
]
