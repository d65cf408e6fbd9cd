"""What every guard sees and returns: one zone-step's inputs (:class:`StepInputs`) and a :class:`Verdict`.

A guard is a function ``(state, inputs, settings) -> Verdict`` over its own small state (a dataclass in
its module; None for a stateless guard). The verdicts of the guards that ran before it are in
``inputs.reasons`` (why the fallback acts so far) and ``inputs.setpoints`` (the setpoints so far).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Protocol, TypeVar

import numpy as np

from service.actions.safety.constants import ArtefactConstants, Band
from service.actions.safety.vocabulary import FallbackReason, OverrideKind
from service.settings import Settings

Override = dict[str, float | str]  # {"action", "kind", "requested", "applied"}: the response's shape


@dataclass
class ObservationCheck:
    vector: np.ndarray  # manifest order; unusable readings hold the bound mid-point
    usable: dict[str, float]
    # (reason, field, message); reason a FallbackReason value (str, so that checks outside the package can
    # add problems without importing it; the observation guard turns it into the enum, refusing others)
    problems: list[tuple[str, str, str]] = field(default_factory=list)


@dataclass(slots=True)
class StepInputs:
    """One step of one zone: the readings judged, the zone's bands and where the setpoints start from."""

    consts: ArtefactConstants
    check: ObservationCheck
    zone_id: str = "z"
    psi: Mapping[str, float] = field(default_factory=dict)
    has_policy: bool = True
    timestamp: float = 0.0
    now: float = 0.0  # the server's wall clock
    policy: Callable[[], np.ndarray] | None = None  # called only on a step the policy acts
    readback: Mapping[int, float] | None = None  # action index -> what the plant runs, as read back
    t_band: Band | None = None
    h_band: Band | None = None
    temp: float | None = None  # the zone temperature reading (usable), if there is a band for it
    rh: float | None = None
    t_v: float | None = None  # how far outside its band (C), None without a band or reading
    h_v: float | None = None
    start: np.ndarray | None = None  # the setpoints the step starts from (recent own, else the plant's)
    cold: bool = True  # no recent setpoint of the layer's own
    refs: list[np.ndarray] = field(default_factory=list)  # the envelope's move references
    reasons: list[FallbackReason] = field(default_factory=list)  # the verdicts so far
    setpoints: np.ndarray | None = None
    supervisory: bool = False  # the site's loop runs the fan (the zone's integration)

    @property
    def usable(self) -> dict[str, float]:
        return self.check.usable


@dataclass(slots=True)
class Verdict:
    """A guard's ruling: reasons the fallback must act (each with its message), or new setpoints with
    the overrides that made them. Treat as read-only (not frozen: a frozen dataclass took 2-3 times as long
    to build here, 3.1-5.1 against 1.1-2.2 us on the shared 2-core machine, and up to three are built per
    step)."""

    reasons: tuple[FallbackReason, ...] = ()
    messages: tuple[str, ...] = ()
    setpoints: np.ndarray | None = None
    overrides: list[Override] | tuple[()] = ()


PASS = Verdict()  # nothing to say (shared: the common case allocates nothing)

S = TypeVar("S")
S_contra = TypeVar("S_contra", contravariant=True)


class Rule(Protocol[S_contra]):
    def __call__(self, state: S_contra, x: StepInputs, s: Settings, /) -> Verdict: ...


def override(
    names: tuple[str, ...], i: int, kind: OverrideKind, requested: float, applied: float
) -> Override:
    return {"action": names[i], "kind": kind, "requested": float(requested), "applied": float(applied)}


def fallback(reason: FallbackReason, message: str) -> Verdict:
    return Verdict((reason,), (message,))
