"""The safety layer: what stands between a generated policy and the plant, as guards read top to bottom.

Per step and zone, :meth:`SafetyLayer.step` builds the step's inputs (:class:`StepInputs`: the readings
judged against the zone's SLA bands, where the setpoints start from) and runs :data:`GUARDS` in order; each
guard is ``(its state, inputs, settings) -> Verdict``. The first five can each give a reason for the
fallback to act; the sixth picks the law or the policy; the last two filter what it asked for.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Generic

import numpy as np

from policy_artefact import Artefact
from policy_artefact.fallback_law import FallbackTuning, cold_start
from service.actions.safety import clock, distrust, trust
from service.actions.safety.clock import ClockState, clock_guard
from service.actions.safety.constants import ArtefactConstants
from service.actions.safety.controller import LawState, controller_guard, no_policy_guard
from service.actions.safety.distrust import DistrustState, distrust_guard
from service.actions.safety.envelope import EnvelopeState, envelope_guard
from service.actions.safety.handoff import HandoffState, handoff_guard
from service.actions.safety.observation import observation_guard
from service.actions.safety.rate_limit import rate_limit_guard
from service.actions.safety.step import Band, ObservationCheck, Override, Rule, S, StepInputs
from service.actions.safety.trust import TrustChange
from service.actions.safety.vocabulary import Controller, FallbackReason
from service.settings import Settings

# enum members as module constants: a class attribute lookup of a member costs ~0.27 us (Python 3.11)
_POLICY, _FALLBACK = Controller.POLICY, Controller.FALLBACK


@dataclass
class ZoneSafety:
    """What one process remembers of a zone between steps: each guard's own state, and the setpoints
    it served last (and the step before)."""

    clock: ClockState = field(default_factory=ClockState)
    handoff: HandoffState = field(default_factory=HandoffState)
    distrust: DistrustState = field(default_factory=DistrustState)
    law: LawState = field(default_factory=LawState)
    envelope: EnvelopeState = field(default_factory=EnvelopeState)
    last_action: np.ndarray | None = None
    prev_action: np.ndarray | None = None  # the setpoints applied the step before last
    states: tuple[Any, ...] = ()  # each guard's state in :data:`GUARDS` order (set by the layer)


@dataclass(frozen=True)
class Guard(Generic[S]):
    """One rule of the layer: its name, where its state lives in :class:`ZoneSafety`, and the rule."""

    name: str
    state: Callable[[ZoneSafety], S]
    rule: Rule[S]


def _stateless(_: ZoneSafety) -> None:
    return None


GUARDS: tuple[Guard[Any], ...] = (
    Guard("observation", _stateless, observation_guard),  # missing / non-finite / out-of-range readings
    Guard("clock", lambda z: z.clock, clock_guard),  # stale or future timestamp
    Guard("handoff", lambda z: z.handoff, handoff_guard),  # outside the SLA band (hysteresis)
    Guard("distrust", lambda z: z.distrust, distrust_guard),  # the policy failed too much of a full window
    Guard("no_policy", _stateless, no_policy_guard),  # no active spec
    Guard("controller", lambda z: z.law, controller_guard),  # a reason above: the law; else the policy
    Guard("rate_limit", _stateless, rate_limit_guard),  # clamp; the policy's also rate limited
    Guard("envelope", lambda z: z.envelope, envelope_guard),  # the policy's moves kept off the band edges
)


@dataclass
class Decision:
    """One step's outcome: the setpoints and why they are what they are."""

    setpoints: np.ndarray
    controller: Controller
    reasons: list[FallbackReason]
    messages: list[str]
    overrides: list[Override]
    temperature_violation: float | None
    humidity_violation: float | None
    fallback_share: float
    distrusted: bool
    newly_distrusted: bool
    handoff: dict[str, Any]
    bands: tuple[Band | None, Band | None]  # the zone's SLA bands this step (temperature, humidity)
    trust_change: TrustChange | None = None  # a trust change made on this step (the caller persists it)
    probation: bool = False  # the policy is on probation
    probation_at: float | None = None  # distrusted: when it is retried; on probation: since when


class SafetyLayer:
    """Per-process safety state of every zone this process serves, and the step decision."""

    def __init__(self, settings: Settings, guards: tuple[Guard[Any], ...] = GUARDS) -> None:
        self._s = settings
        self._zones: dict[str, ZoneSafety] = {}
        self.guards = guards
        self._rules = tuple(g.rule for g in guards)
        self.tuning: FallbackTuning = settings.fallback_tuning

    @property
    def window_steps(self) -> int:
        return trust.window_steps(self._s)

    def controls(self, art: Artefact) -> ArtefactConstants:
        """The artefact's constants (roles, layout, bounds, bands), computed once per artefact."""
        return ArtefactConstants.of(art)

    def zone(self, zone_id: str) -> ZoneSafety:
        z = self._zones.get(zone_id)
        if z is None:  # not setdefault: building the state per call cost more than the dict lookup
            z = self._zones[zone_id] = ZoneSafety()
            z.states = tuple(g.state(z) for g in self.guards)  # the guards mutate them, never replace
        return z

    def forget(self, zone_id: str) -> None:
        """The zone was archived: its state (hand-off, distrust window, last setpoints) goes with it."""
        self._zones.pop(zone_id, None)

    @property
    def zones(self) -> int:
        """Zones with safety state in this process."""
        return len(self._zones)

    def recent(self, state: ZoneSafety, timestamp: float) -> bool:
        """Whether the zone's last served setpoints still describe the plant at ``timestamp``."""
        return clock.recent(state.clock, timestamp, self._s)

    def recent_setpoints(self, zone_id: str, timestamp: float) -> np.ndarray | None:
        """The setpoints last served the zone (policy or fallback, after the safety layer) if recent at
        ``timestamp``, else None; what a previous-action observation is filled with."""
        state = self._zones.get(zone_id)
        if state is None or state.last_action is None or not self.recent(state, timestamp):
            return None
        return state.last_action

    def sync_trust(
        self,
        state: ZoneSafety,
        version: int,
        distrusted: bool,
        probation_at: float | None = None,
        probation_count: int = 0,
    ) -> None:
        """Adopt the zone row's trust state when its version moves (re-enable, new revision, another
        process's distrust or probation); a re-enabled policy gets the zone back at once."""
        if distrust.sync_trust(state.distrust, version, distrusted, probation_at, probation_count):
            state.handoff.on_fallback, state.handoff.in_band_steps = False, 0

    def step(
        self,
        zone_id: str,
        art: Artefact,
        check: ObservationCheck,
        psi: Mapping[str, float],
        has_policy: bool,
        timestamp: float,
        now: float,
        policy: Callable[[], np.ndarray],
        readback: Mapping[int, float] | None = None,
        supervisory: bool = False,
    ) -> Decision:
        """Decide who acts this step and with which setpoints; ``policy()`` is called only if it acts.
        ``readback``: action index -> the setpoint the plant runs now, as the client read it back (the
        previous-action observations it sent itself); used when the layer has no recent setpoint of its own
        (and, ``supervisory``, for the airflow the site's loop runs)."""
        s, z = self._s, self.zone(zone_id)
        x = self.inputs(
            z, ArtefactConstants.of(art), check, zone_id, psi, has_policy, timestamp, now, policy, readback,
            supervisory,
        )  # fmt: skip
        messages: list[str] = []
        overrides: list[Override] = []
        for rule, state in zip(self._rules, z.states, strict=True):
            v = rule(state, x, s)
            if v.reasons:
                x.reasons.extend(v.reasons)
                messages.extend(v.messages)
            if v.setpoints is not None:
                x.setpoints = v.setpoints
                overrides.extend(v.overrides)
        assert x.setpoints is not None
        z.prev_action = z.last_action if not x.cold else None
        z.last_action = x.setpoints
        clock.advance(z.clock, timestamp, s)
        d = z.distrust
        distrust.served(d, not x.reasons)
        return Decision(
            x.setpoints,
            _FALLBACK if x.reasons else _POLICY,
            x.reasons,
            messages,
            overrides,
            x.t_v,
            x.h_v,
            d.share,
            d.distrusted,
            d.newly,
            z.handoff.report(s),
            (x.t_band, x.h_band),
            d.change,
            d.probation,
            d.probation_at,
        )

    def inputs(
        self,
        z: ZoneSafety,
        c: ArtefactConstants,
        check: ObservationCheck,
        zone_id: str,
        psi: Mapping[str, float],
        has_policy: bool,
        timestamp: float,
        now: float,
        policy: Callable[[], np.ndarray] | None,
        readback: Mapping[int, float] | None = None,
        supervisory: bool = False,
    ) -> StepInputs:
        """The step's inputs: the zone's bands from psi and the SLA, the readings judged against them, and
        where the setpoints start from. Without a recent setpoint of its own the layer starts from what
        the plant runs now (:func:`cold_start`: the client's read-back, else the measured supply air and
        the safe side; a policy's first step is rate limited from there too). The envelope needs a
        setpoint this process applied (a first reading's coil rise may be stale), or, cold, the plant's
        own setpoints read back by the client for every action."""
        usable = check.usable
        t_band, h_band = c.temperature_band.band(psi), c.humidity_band.band(psi)
        temp = rh = t_v = h_v = None
        if t_band is not None:
            temp = usable.get(t_band.reading)
            t_v = t_band.violation(temp)
        if h_band is not None:
            rh = usable.get(h_band.reading)
            h_v = h_band.violation(rh)
        own = z.last_action if clock.recent(z.clock, timestamp, self._s) else None
        if own is None:
            start = cold_start(c.layout, usable.get(c.roles["supply_temperature"]), readback)
            refs = [start] if readback and len(readback) == len(start) else []
        else:
            start = own
            refs = [own] if z.prev_action is None else [own, z.prev_action]
        # positional: the keyword form costs ~1 us more per step
        return StepInputs(
            c, check, zone_id, psi, has_policy, timestamp, now, policy, readback,
            t_band, h_band, temp, rh, t_v, h_v, start, own is None, refs, [], None, supervisory,
        )  # fmt: skip
