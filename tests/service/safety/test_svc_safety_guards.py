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
from service.actions.safety.distrust import DistrustState, distrust_guard, sync_trust
from service.actions.safety.envelope import EnvelopeState, envelope_guard
from service.actions.safety.handoff import HandoffState, handoff_guard
from service.actions.safety.observation import check_readings, observation_guard
from service.actions.safety.rate_limit import rate_limit_guard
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


def inputs(zone: float | None = 24.0, supply: float = 18.0, t: float = 0.0, **kw: object) -> StepInputs:
    """A step of the test zone: the readings judged against its band as the layer does."""
    obs = {"zone_air_temperature": zone, "supply_air_temperature": supply, "it_power": 90.0}
    obs["workload_utilisation"] = 0.5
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


def test_distrust_share_over_the_window_and_the_flag_set_once():
    s = settings(distrust_window_s=10 * 900.0, distrust_share=0.25)  # 10 steps, distrusted above 2.5
    d = DistrustState()
    sla = [FallbackReason.SLA_VIOLATION]
    got = []
    for k in range(4):
        v = distrust_guard(d, inputs(t=900.0 * k, reasons=list(sla)), s)
        got.append((d.share, d.newly, v.reasons))
    assert got[:2] == [(0.1, False, ()), (0.2, False, ())]
    assert got[2] == (pytest.approx(0.3), True, (FallbackReason.POLICY_DISTRUSTED,))
    assert got[3] == (pytest.approx(0.4), False, (FallbackReason.POLICY_DISTRUSTED,))  # newly only once
    # a stale step is not an SLA fallback; steps older than the window drop out
    distrust_guard(d, inputs(t=900.0 * 4, reasons=[FallbackReason.STALE]), s)
    assert d.share == pytest.approx(0.4)
    distrust_guard(d, inputs(t=900.0 * 13), s)
    assert d.share == pytest.approx(0.0) and d.distrusted  # the flag stays until re-enabled
    assert sync_trust(d, 7, False) and not d.distrusted and not d.history
    assert not sync_trust(d, 7, True)  # the same version: nothing adopted
    assert not d.distrusted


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
