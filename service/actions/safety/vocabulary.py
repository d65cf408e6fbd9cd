"""The safety layer's words, defined once: who set the setpoints, why the fallback acts, what changed the
policy's setpoints. The response schemas (``service.actions.schemas``), the metrics' label vocabularies
(``service.metrics``) and the guards use these; the strings are the wire values."""

from __future__ import annotations

from enum import StrEnum


class Controller(StrEnum):
    """Which controller set a step's setpoints (the response's mode and safety.controller)."""

    POLICY = "policy"
    FALLBACK = "fallback"


class FallbackReason(StrEnum):
    """Why the fallback serves a step (safety.fallback_reasons), in the order the guards give them."""

    MISSING = "missing"  # a reading is null or absent
    NON_FINITE = "non_finite"  # NaN or infinite
    OUT_OF_RANGE = "out_of_range"  # outside the artefact's plausible range
    STALE = "stale"  # the timestamp is too old (or too far ahead)
    SLA_VIOLATION = "sla_violation"  # outside the SLA band beyond the hand-off margin
    RECOVERING = "recovering"  # back in band: the dwell before the policy returns
    POLICY_DISTRUSTED = "policy_distrusted"  # the fallback served too much of the window
    NO_POLICY = "no_policy"  # the zone has no active spec


class OverrideKind(StrEnum):
    """What changed one of the policy's setpoints (safety.overrides[].kind)."""

    CLAMP = "clamp"  # actuator bounds
    RATE_LIMIT = "rate_limit"  # max change per step
    ENVELOPE = "envelope"  # a move predicted to take the zone within the envelope margin of its band edge


# the steps that count towards the distrust share: the fallback served for the SLA
SLA_REASONS = frozenset({FallbackReason.SLA_VIOLATION, FallbackReason.RECOVERING})
