"""Each safety guard on plain inputs: its own state, a StepInputs built from lists (no artefact folder),
the service's Settings. What the layer composes (service.actions.safety.GUARDS) is tested end to end in
test_svc_safety.py and the action replay."""

from __future__ import annotations

import gc
from types import SimpleNamespace

import numpy as np
import pytest

from service.actions.safety import GUARDS, ArtefactConstants, Band, FallbackReason, OverrideKind, StepInputs
from service.actions.safety.clock import REANCHOR_STEPS, ClockState, advance, clock_guard
from service.actions.safety.controller import LawState, controller_guard, no_policy_guard
from service.actions.safety.distrust import (
    DistrustState,
    distrust_guard,
    served,
    sync_trust,
)
from service.actions.safety.envelope import EnvelopeState, envelope_guard
from service.actions.safety.handoff import HandoffState, handoff_guard
from service.actions.safety.observation import check_readings, observation_guard
from service.actions.safety.rate_limit import rate_limit_guard
from service.actions.safety.trust import TrustEvent, probation_wait
from service.settings import Settings

NAMES = ("zone_air_temperature", "supply_air_temperature", "it_power", "workload_utilisation")
ACTIONS = ("supply_air_temperature_setpoint", "airflow_fraction")
# band 23..25 C with the setpoint 24 C; supply setpoint 12..28 C, airflow 0.3..1.0
CONSTS = ArtefactConstants.build(
    NAMES, [0, 0, 0, 0], [60, 60, 500, 1], ["C", "C", "kW", "1"], ACTIONS, [12, 0.3], [28, 1.0], [18, 1.0],
    {"temperature_band": 1.0}, family="t",
)  # fmt: skip
PSI = {"temperature_setpoint": 24.0}


def settings(**kw: object) -> Settings:
    return Settings(database_url="sqlite://", **kw)  # type: ignore[arg-type]


def inputs(
    zone: float | None = 24.0, supply: float = 18.0, t: float = 0.0, util: float = 0.5, **kw: object
) -> StepInputs:
    """A step of the test zone: the readings judged against its band as the layer does."""
    obs = {"zone_air_temperature": zone, "supply_air_temperature": supply, "it_power": 90.0}
    obs["workload_utilisation"] = util
    check = check_readings(CONSTS, obs)
    band = CONSTS.temperature_band.band(PSI)
    assert band is not None
    temp = check.usable.get(band.reading)
    x = StepInputs(
        CONSTS, check, psi=PSI, timestamp=t, now=t, t_band=band, temp=temp, t_v=band.violation(temp)
    )
    for k, v in kw.items():
        setattr(x, k, v)
    return x


def test_the_layer_runs_the_guards_in_one_order():
    assert [g.name for g in GUARDS] == [
        "observation", "clock", "handoff", "distrust", "no_policy", "controller", "rate_limit", "envelope",
    ]  # fmt: skip


def test_observation_guard_gives_each_reason_once_with_every_message():
    s = settings()
    x = inputs(zone=None, supply=float("nan"))
    x.check.problems.append((FallbackReason.MISSING, "observation.it_power", "it_power is missing"))
    v = observation_guard(None, x, s)
    assert v.reasons == (FallbackReason.MISSING, FallbackReason.NON_FINITE)
    assert len(v.messages) == 3 and "observation.zone_air_temperature is missing" in v.messages[0]
    assert observation_guard(None, inputs(), s).reasons == ()
    x = inputs()
    x.check.problems.append(("unplausible", "observation.it_power", "?"))  # not a word of the vocabulary
    with pytest.raises(ValueError, match="'unplausible' is not a valid FallbackReason"):
        observation_guard(None, x, s)
    c = check_readings(CONSTS, {"zone_air_temperature": 99.0})
    assert c.problems[0][0] == "out_of_range" and "[0, 60] C" in c.problems[0][2]
    assert c.vector[0] == 30.0  # an unusable reading holds the bound mid-point


def test_clock_guard_server_clock_stale_and_future():
    s = settings()
    c = ClockState()
    assert clock_guard(c, inputs(t=1000.0, now=1000.0 + 1801.0), s).reasons == (FallbackReason.STALE,)
    assert clock_guard(c, inputs(t=1000.0, now=1000.0 + 1800.0), s).reasons == ()
    future = clock_guard(c, inputs(t=1000.0 + 301.0, now=1000.0), s)
    assert future.reasons == (FallbackReason.STALE,) and "+301 s" not in future.messages[0]
    assert "-301 s from the server clock" in future.messages[0]


def test_zone_clock_reanchors_after_a_jump_but_not_behind_a_replayed_buffer():
    s = settings(staleness_clock="zone")
    c = ClockState()
    for t in (0.0, 900.0):
        assert clock_guard(c, inputs(t=t), s).reasons == ()
        advance(c, t, s)
    advance(c, 100_000.0, s)  # one bad timestamp far ahead: the zone clock jumped
    assert c.jumped_from == 900.0
    verdicts = []
    for k in range(REANCHOR_STEPS):
        t = 1800.0 + 900.0 * k
        verdicts.append(clock_guard(c, inputs(t=t), s).reasons)
        advance(c, t, s)
    assert verdicts == [(FallbackReason.STALE,)] * (REANCHOR_STEPS - 1) + [()]
    assert c.last_t == 1800.0 + 900.0 * (REANCHOR_STEPS - 1) and c.jumped_from is None
    # a clock that advanced step by step: old readings behind it stay stale however many agree
    c = ClockState()
    for t in np.arange(0.0, 20 * 900.0, 900.0):
        advance(c, float(t), s)
    for k in range(5):
        assert clock_guard(c, inputs(t=900.0 * k), s).reasons == (FallbackReason.STALE,)


def test_handoff_enters_after_n_steps_past_the_margin_and_returns_after_m_inside():
    s = settings(handoff_enter_steps=3, handoff_return_steps=4)
    h = HandoffState()
    past = 25.0 + 0.3  # past the 0.2 C margin, inside the 0.5 C "at once" margin
    assert [handoff_guard(h, inputs(zone=past), s).reasons for _ in range(3)] == [
        (),
        (),
        (FallbackReason.SLA_VIOLATION,),
    ]
    # back inside the band by less than the return margin (0.3 C): no progress towards the return
    assert handoff_guard(h, inputs(zone=24.8), s).reasons == (FallbackReason.RECOVERING,)
    assert h.in_band_steps == 0
    out = [handoff_guard(h, inputs(zone=24.0), s).reasons for _ in range(4)]
    assert out == [(FallbackReason.RECOVERING,)] * 3 + [()] and not h.on_fallback
    assert h.report(s) == {"state": "policy", "in_band_steps": 0, "return_after_steps": 4}
    # past the larger margin: at once; a missing reading leaves the latch where it is
    assert handoff_guard(HandoffState(), inputs(zone=25.6), s).reasons == (FallbackReason.SLA_VIOLATION,)
    h = HandoffState(on_fallback=True, in_band_steps=2)
    assert handoff_guard(h, inputs(zone=None), s).reasons == (FallbackReason.RECOVERING,)
    assert h.in_band_steps == 2
    # one step inside the margin resets the count of steps past it
    h = HandoffState()
    for zone in (past, past, 24.0, past, past):
        assert handoff_guard(h, inputs(zone=zone), s).reasons == ()


def _run(d: DistrustState, s: Settings, zone_of, steps: int, t0: float = 0.0, h: HandoffState | None = None):
    """The hand-off and distrust guards composed as the layer does (the policy serves a step no guard gave a
    reason for); ``zone_of(k, d)`` is the zone temperature read on step k. Returns per step (reasons,
    the trust change)."""
    h = h or HandoffState()
    out = []
    for k in range(steps):
        x = inputs(zone=zone_of(k, d), t=t0 + 900.0 * k)
        for rule, state in ((handoff_guard, h), (distrust_guard, d)):
            x.reasons.extend(rule(state, x, s).reasons)
        served(d, not x.reasons)
        out.append((list(x.reasons), d.change))
    return out


def test_january_partial_window_and_recovery_steps_do_not_distrust():
    """Issue 24: the first hours' out-of-band steps and their recovery dwell put the fallback on a third of
    the first 33 steps (the old rule's share, over that partial window, distrusted the policy for the
    month). Judged on the policy's own steps, and only after a full window, it stays trusted."""
    s = settings()
    excursion = {1: 25.6, 2: 25.3, 11: 25.6, 12: 25.3}  # two hand-offs (at once past 0.5 C, still out)
    d, h = DistrustState(), HandoffState()
    got = _run(d, s, lambda k, d: excursion.get(k, 24.0), 12, h=h)
    assert d.share == 1.0 > s.distrust_share  # the policy's 2 judged steps so far both failed ...
    got += _run(d, s, lambda k, d: excursion.get(k + 12, 24.0), 21, t0=12 * 900.0, h=h)
    assert not d.distrusted and all(c is None for _, c in got)  # ... but a partial window decides nothing
    assert sum(bool(r) for r, _ in got) == 18  # 2 x (2 sla_violation + 7 recovering) of the 33 steps
    assert [r for r, _ in got[1:3]] == [[FallbackReason.SLA_VIOLATION]] * 2
    assert [r for r, _ in got[3:10]] == [[FallbackReason.RECOVERING]] * 7  # the policy serves step 10
    assert list(d.history)[:3] == [(900.0, True), (11 * 900.0, True), (21 * 900.0, False)]
    # a month of it (the same excursions every day) never distrusts: 2 failed of the day's judged steps
    d = DistrustState()
    got = _run(d, s, lambda k, d: excursion.get(k % 96, 24.0), 30 * 96)
    assert not d.distrusted and all(c is None for _, c in got)
    assert d.share == pytest.approx(2 / len(d.history)) and d.share < 0.03


def test_recovery_steps_are_not_judged():
    s = settings()
    d = DistrustState()
    _run(d, s, lambda k, d: {1: 25.6, 2: 25.3}.get(k, 24.0), 12)
    # judged: step 1 (policy served step 0; out of band), then step 11 (the policy back after the dwell)
    assert list(d.history) == [(900.0, True), (11 * 900.0, False)]


def test_a_bad_policy_is_distrusted_after_the_full_window_not_before():
    s = settings()  # a window of 96 steps, distrusted above 25 %

    def bad(k: int, d: DistrustState) -> float:  # the zone leaves the band on every step the policy serves
        return 25.6 if d.policy_last else 24.0

    d = DistrustState()
    got = _run(d, s, bad, 110)
    changes = [(k, c) for k, (_, c) in enumerate(got) if c is not None]
    assert len(changes) == 1
    k, c = changes[0]
    assert k == 95 and c.event is TrustEvent.DISTRUSTED  # the 96th step: the full window
    assert c.share == 1.0 and c.probation_count == 0
    assert c.probation_at == 95 * 900.0 + s.distrust_probation_after_s
    assert FallbackReason.POLICY_DISTRUSTED in got[96][0]
    # a documented minimum of steps decides earlier
    d = DistrustState()
    got = _run(d, settings(distrust_min_steps=24), bad, 30)
    assert [k for k, (_, c) in enumerate(got) if c is not None] == [23]


def test_probation_after_the_set_time_back_to_distrusted_if_it_fails_then_restored():
    s = settings(distrust_min_steps=16, distrust_probation_after_s=4 * 900.0, distrust_probation_min_steps=4)
    policy_bad = [True]

    def zone(k: int, d: DistrustState) -> float:
        return 25.6 if d.policy_last and policy_bad[0] else 24.0

    d = DistrustState()
    got = _run(d, s, zone, 80)
    events = [(k, c.event, c.probation_count) for k, (_, c) in enumerate(got) if c is not None]
    # distrusted at step 15; probation 4 steps later (t >= 15*900 + 3600: step 19); the policy fails again on
    # its 4 judged steps (one per hand-off cycle): distrusted, the wait doubled (8 steps), retried then
    k_fail = events[2][0]
    assert events[:4] == [
        (15, TrustEvent.DISTRUSTED, 0),
        (19, TrustEvent.PROBATION, 0),
        (k_fail, TrustEvent.DISTRUSTED, 1),
        (k_fail + 8, TrustEvent.PROBATION, 1),
    ]
    assert got[k_fail][1].probation_at == k_fail * 900.0 + 2 * 4 * 900.0  # doubled
    assert all(FallbackReason.POLICY_DISTRUSTED in r for r, _ in got[16:19])  # off until the probation
    assert all(FallbackReason.POLICY_DISTRUSTED in r for r, _ in got[k_fail + 1 : k_fail + 8])
    assert got[19][0] == [] and got[20][0] == [FallbackReason.SLA_VIOLATION]  # served, and guarded
    # a policy that behaves on probation is trusted again after distrust_min_steps, the count back to 0
    policy_bad[0] = False
    got = _run(d, s, zone, 60, t0=80 * 900.0)
    changes = [c for _, c in got if c is not None]
    assert [c.event for c in changes][-1] is TrustEvent.RESTORED
    assert not d.distrusted and not d.probation and d.probation_count == 0 and d.probation_at is None


def test_the_wait_doubles_and_is_bounded():
    s = settings(distrust_probation_after_s=3600.0, distrust_probation_max_s=5 * 3600.0)
    assert [probation_wait(s, n) for n in range(5)] == [3600.0, 7200.0, 14400.0, 18000.0, 18000.0]


def test_sync_trust_adopts_the_rows_state():
    s = settings(distrust_min_steps=4)
    d = DistrustState()
    sync_trust(d, 7, False)
    _run(d, s, lambda k, d: 25.6 if d.policy_last else 24.0, 4)
    assert d.distrusted and d.change is not None and d.change.version == 7  # written against version 7
    assert d.version == 8  # ... expecting the version the write makes
    assert not sync_trust(d, 7, False) and d.distrusted  # a row read before the write: ignored
    assert not sync_trust(d, 8, True, d.probation_at, 0) and d.distrusted  # the write itself: no change
    assert sync_trust(d, 9, False) and not d.distrusted and not d.history  # re-enabled by an operator
    # our write refused (an operator re-enabled first, at the version we expected): the row wins
    d.distrusted, d.version = True, 10
    assert sync_trust(d, 10, False) and not d.distrusted
    # another process distrusted it, then began the probation: adopted, the probation's window afresh
    assert not sync_trust(d, 11, True, 5000.0, 2) and d.distrusted and d.probation_at == 5000.0
    assert not sync_trust(d, 12, False, 6000.0, 2)  # probation: not a re-enable (no hand-off reset)
    assert d.probation and not d.distrusted and d.probation_count == 2 and d.served == 0


def test_no_policy_and_controller_pick_the_law_or_the_policy():
    s = settings()
    assert no_policy_guard(None, inputs(has_policy=False, zone_id="z9"), s).reasons == (
        FallbackReason.NO_POLICY,
    )
    assert no_policy_guard(None, inputs(), s).reasons == ()
    start = np.array([20.0, 0.6])
    law = LawState()

    def never() -> np.ndarray:
        raise AssertionError("the policy is not called on a fallback step")

    x = inputs(zone=26.0, supply=20.0, start=start, policy=never, reasons=[FallbackReason.SLA_VIOLATION])
    v = controller_guard(law, x, s)
    assert v.setpoints is not None and law.law is not None
    assert v.setpoints[0] < 20.0 and v.setpoints[1] == pytest.approx(0.6 + 0.07)  # cools; airflow ramps up
    want = np.array([21.0, 0.5])
    v = controller_guard(law, inputs(start=start, policy=want.copy), s)
    assert v.setpoints is not None and v.setpoints.tolist() == want.tolist() and law.law is None


def test_rate_limit_caps_a_policy_step_and_only_clamps_a_fallback_step():
    s = settings(rate_limit_fraction=0.25)  # 4 C of supply setpoint, 0.175 of airflow per step
    x = inputs(start=np.array([20.0, 0.5]), setpoints=np.array([30.0, 0.55]))
    v = rate_limit_guard(None, x, s)
    assert v.setpoints is not None and v.setpoints.tolist() == [24.0, 0.55]
    assert [(o["kind"], o["requested"], o["applied"]) for o in v.overrides] == [
        (OverrideKind.CLAMP, 30.0, 28.0),
        (OverrideKind.RATE_LIMIT, 28.0, 24.0),
    ]
    x = inputs(start=np.array([20.0, 0.5]), setpoints=np.array([30.0, 0.55]), reasons=[FallbackReason.STALE])
    v = rate_limit_guard(None, x, s)
    assert v.setpoints is not None and v.setpoints.tolist() == [28.0, 0.55]
    assert [o["kind"] for o in v.overrides] == [OverrideKind.CLAMP]


def test_envelope_blocks_a_move_predicted_past_the_margin():
    """Zone 24.5 C on 18 C supply air (coil rise 6.5 K), margin 0.2 C: a supply setpoint above 18.3 C is
    predicted past 24.8 C; the airflow held, so the prediction is zone = setpoint + 6.5."""
    s = settings(envelope_margin_c=0.2)
    last = np.array([18.0, 0.65])
    e = EnvelopeState()
    x = inputs(zone=24.5, supply=18.0, start=last, refs=[last], setpoints=np.array([21.0, 0.65]))
    v = envelope_guard(e, x, s)
    assert v.setpoints is not None and v.setpoints[0] == pytest.approx(18.3) and v.setpoints[1] == 0.65
    assert [(o["action"], o["kind"]) for o in v.overrides] == [(ACTIONS[0], OverrideKind.ENVELOPE)]
    x = inputs(zone=24.5, supply=18.0, start=last, refs=[last], setpoints=np.array([18.2, 0.65]))
    v = envelope_guard(e, x, s)  # a move inside the margin passes untouched
    assert v.setpoints is not None and v.setpoints.tolist() == [18.2, 0.65] and not v.overrides
    # no reference to count from (a cold step without a full read-back), or a fallback step: nothing to do
    assert (
        envelope_guard(e, inputs(zone=24.5, refs=[], setpoints=np.array([21.0, 0.65])), s).setpoints is None
    )
    x = inputs(zone=24.5, refs=[last], setpoints=np.array([21.0, 0.65]), reasons=[FallbackReason.STALE])
    assert envelope_guard(e, x, s).setpoints is None


def test_envelope_predicts_the_coming_step_load():
    """A scheduled step down (utilisation 1.0 last step, 0.5 now): with the idle-share prior (0.3) the
    coming heat is 0.65 of what the 6 K coil rise shows, so holding 18 C supply air would put the zone at
    18 + 3.9 = 21.9 C, below the 23.2 C floor; the supply setpoint rises to 23.2 - 3.9 = 19.3 C. The same
    step with the load held passes untouched, and a stale utilisation (over 1.5 steps old) predicts no
    change."""
    s = settings(envelope_margin_c=0.2)
    last = np.array([18.0, 0.65])

    def step(e: EnvelopeState, t: float, util: float) -> np.ndarray | None:
        """The envelope's setpoints where it moved any (None: the policy's passed untouched)."""
        x = inputs(zone=24.0, supply=18.0, t=t, util=util, start=last, refs=[last], setpoints=last.copy())
        v = envelope_guard(e, x, s)
        return v.setpoints if v.overrides else None

    e = EnvelopeState()
    assert step(e, 0.0, 1.0) is None  # the first step: no load seen before, nothing predicted
    out = step(e, 900.0, 0.5)
    assert out is not None and out[0] == pytest.approx(23.2 - 6.0 * 0.65) and out[1] == 0.65
    held = EnvelopeState()
    step(held, 0.0, 0.5)
    assert step(held, 900.0, 0.5) is None
    stale = EnvelopeState()
    step(stale, 0.0, 1.0)
    assert step(stale, 2 * 900.0, 0.5) is None


def test_envelope_in_a_supervisory_zone_predicts_with_the_loops_airflow_range():
    """The site's loop runs the fan (read back at 0.5; range 0.3..1.0) and holds the zone while it has
    room: 24 C on 18 C supply air is 3 (fraction x K) of heat. At the loop's maximum 21 C supply air leaves
    the zone at 24 C, inside the 24.8 C cap, so the policy's 21 C passes (a direct zone at its 0.65 airflow
    would have been held at 18.8 C); after a step down to 0.65 of the heat, 15 C supply air would overcool
    the zone with the loop at its minimum (15 + 1.95 / 0.3 = 21.5 C): raised to 23.2 - 6.5 = 16.7 C."""
    s = settings(envelope_margin_c=0.2)
    last = np.array([18.0, 0.65])

    def step(e: EnvelopeState, t: float, util: float, want: float, **kw: object) -> np.ndarray | None:
        x = inputs(
            zone=24.0, supply=18.0, t=t, util=util, start=last, refs=[last], setpoints=np.array([want, 0.65]),
            readback={0: 18.0, 1: 0.5}, **kw,
        )  # fmt: skip
        v = envelope_guard(e, x, s)
        return v.setpoints if v.overrides else None

    assert step(EnvelopeState(), 0.0, 0.5, 21.0, supervisory=True) is None
    direct = step(EnvelopeState(), 0.0, 0.5, 21.0)
    assert direct is not None and direct[0] == pytest.approx(18.8)
    e = EnvelopeState()
    step(e, 0.0, 1.0, 18.0, supervisory=True)
    out = step(e, 900.0, 0.5, 15.0, supervisory=True)
    assert out is not None and out[0] == pytest.approx(23.2 - 0.5 * 6.0 * 0.65 / 0.3)


def test_envelope_steps_the_coil_water_of_a_short_coil_past_the_hot_margin():
    consts = ArtefactConstants.build(
        NAMES, [0, 0, 0, 0], [60, 60, 500, 1], ["C", "C", "kW", "1"],
        (*ACTIONS, "chilled_water_setpoint"), [12, 0.3, 5], [28, 1.0, 17], [18, 1.0, 7],
        {"temperature_band": 1.0},
    )  # fmt: skip
    s = settings()
    last = np.array([16.0, 0.5, 15.0])
    obs = {"zone_air_temperature": 24.9, "supply_air_temperature": 20.0, "it_power": 90.0}
    check = check_readings(consts, dict(obs, workload_utilisation=0.5))
    band = Band("zone_air_temperature", 23.0, 25.0)
    e = EnvelopeState()
    x = StepInputs(
        consts, check, t_band=band, temp=24.9, t_v=0.0, start=last, refs=[last], setpoints=last.copy()
    )
    v = envelope_guard(e, x, s)
    step = s.fallback_tuning.ramp_fraction * 12.0
    assert v.setpoints is not None and v.setpoints[2] == pytest.approx(15.0 - step) and e.coil_hold


class FakeArtefact:
    """What ArtefactConstants reads of an artefact (weakly referenceable, like policy_artefact.Artefact)."""

    def __init__(self, high: float) -> None:
        self.family = "f"
        self.manifest = SimpleNamespace(  # the typed fields the constants read
            observations=[SimpleNamespace(unit="C")],
            sla=SimpleNamespace(by_name={"temperature_band": 1.0}),
            control_roles=None,
        )
        self.obs_names = ["zone_air_temperature"]
        self.obs_low, self.obs_high = np.array([0.0]), np.array([high])
        self.action_names = ["supply_air_temperature_setpoint"]
        self.act_low, self.act_high, self.act_conservative = (
            np.array([12.0]),
            np.array([28.0]),
            np.array([18.0]),
        )


def test_artefact_constants_are_cached_by_identity_and_dropped_with_the_artefact():
    """One derivation per artefact; the entry goes when the artefact is freed (a reused id() can never
    find another artefact's constants, and reloads do not grow the cache)."""
    from service.actions.safety import constants as mod

    cache = mod._Cache()
    a = FakeArtefact(50.0)
    first = cache.get(a)  # type: ignore[arg-type]
    assert cache.get(a) is first and len(cache) == 1  # type: ignore[arg-type]
    assert first.temperature_band.band(PSI) == Band("zone_air_temperature", 23.0, 25.0)
    for n in range(20):  # reloads: each artefact freed before the next (which may get the same id)
        b = FakeArtefact(float(n))
        assert cache.get(b).obs_high == [float(n)]  # type: ignore[arg-type]
        del b
        gc.collect()
        assert len(cache) == 1
    del a
    gc.collect()
    assert len(cache) == 0


def test_the_guards_stay_small_and_read_the_manifest_in_one_place():
    """Issue 28's bars for the package: each guard module <= 150 lines, none over 500, and the manifest
    read by string only in constants.py (the one place to switch to typed fields)."""
    from pathlib import Path

    import service.actions.safety as pkg

    files = {p.name: p.read_text() for p in Path(pkg.__file__).parent.glob("*.py")}
    guards = ("observation", "clock", "handoff", "distrust", "controller", "rate_limit", "envelope", "coil")
    assert {f"{g}.py" for g in guards} <= set(files)
    assert all(len(files[f"{g}.py"].splitlines()) <= 150 for g in guards)
    assert all(len(text.splitlines()) <= 500 for text in files.values())
    assert [name for name, text in files.items() if ".manifest" in text] == ["constants.py"]
