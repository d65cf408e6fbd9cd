"""Guard 8, the envelope: the policy's (clamped, rate-limited) setpoints are kept out of moves predicted to
take the zone past ``envelope_margin_c`` inside its band edges. When the zone already is past that margin,
the move must be predicted to bring it ``envelope_return_fraction`` of the way back: counted from the last
setpoints, which the next step's move starts from again, that is integral action on the excess.

Prediction (:mod:`.prediction`, energy balance with the measured coil rise ``dT = zone - supply air``): the
zone moves one to one with the supply setpoint and ``dT`` scales with the coming step's IT load (the
zone's load model, kept here every step: :mod:`policy_artefact.load_model`) over the airflow, old /
proposed in a direct zone, counted from each of ``x.refs`` (the last setpoints and the ones before: the
reading may not show the last move yet; the stricter prediction holds); in a supervisory zone whatever
airflow the site's loop picks within its range. Only the supply setpoint is moved; in a direct zone the
airflow is held at its last value when no supply setpoint could compensate. Where the coil does not reach its setpoint (supply air more than
:data:`COIL_SHORT_C` above it) past the hot margin, the coil's water steps instead (:mod:`.coil`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from policy_artefact.fallback_law import clip_float
from policy_artefact.load_model import Fit, load_ratio, update_fit
from service.actions.safety.coil import coil_water
from service.actions.safety.prediction import loop_supply_range, supply_range
from service.actions.safety.step import PASS, StepInputs, Verdict, override
from service.actions.safety.vocabulary import OverrideKind
from service.settings import Settings

SUPPLY_HEADROOM_C = 1.0  # below this much supply-air headroom the policy may not cut airflow
COIL_SHORT_C = 0.5  # supply air this far above its last setpoint = the coil is at its reach
# enum members as module constants: a class attribute lookup of a member costs ~0.27 us (Python 3.11)
_ENVELOPE = OverrideKind.ENVELOPE


@dataclass
class EnvelopeState:
    coil_hold: bool = False  # the coil's water stepped to (and held on) its safe side for a short coil
    utilisation: float | None = None  # read at the last step (the load the readings now show)
    utilisation_at: float = -math.inf  # its timestamp
    load_fit: Fit | None = None  # IT power against utilisation (load_model), kept on every step


def coming_load(e: EnvelopeState, x: StepInputs, s: Settings) -> float:
    """The coming step's IT load over the one the readings show (1.0 without a recent utilisation); the
    load model learns from this step's IT power reading. Runs on every step, fallback steps included."""
    c, tuning = x.consts, s.fallback_tuning
    u_now = x.check.usable.get(c.roles["utilisation"])
    u_old, recent = e.utilisation, x.timestamp - e.utilisation_at <= 1.5 * s.control_step_s
    e.utilisation, e.utilisation_at = u_now, x.timestamp
    if u_now is None or u_old is None or not recent:
        return 1.0
    e.load_fit = update_fit(e.load_fit, u_old, x.check.usable.get(c.roles["it_power"]), tuning.load_memory)
    return load_ratio(e.load_fit, u_now, u_old, tuning.idle_share)


def envelope_guard(e: EnvelopeState, x: StepInputs, s: Settings) -> Verdict:
    """Policy steps only (a fallback step releases the coil hold; the load model learns on every step)."""
    c, t_band = x.consts, x.t_band
    load = coming_load(e, x, s)
    temp = None if x.reasons else x.check.usable.get(c.roles["zone_temperature"])
    if t_band is None or temp is None or not x.refs:
        e.coil_hold = False
        return PASS
    assert x.setpoints is not None
    lay, sa = c.layout, x.check.usable.get(c.roles["supply_temperature"])
    # Python floats (2-element numpy arrays cost more per operation than the arithmetic)
    want, low, high = x.setpoints.tolist(), c.act_low, c.act_high
    out, refs = list(want), [ref.tolist() for ref in x.refs]
    i, a, last = lay.supply, lay.airflow, refs[0]
    d_t = max(0.0, temp - (sa if sa is not None else last[i]))
    m, back = s.envelope_margin_c, s.envelope_return_fraction
    # past the margin already: the move must bring the zone `back` of the way to it (never demand more)
    cap = max(t_band.high - m, temp - back * (temp - (t_band.high - m)))
    floor = min(t_band.low + m, temp + back * (t_band.low + m - temp))
    short = bool(lay.others) and sa is not None and sa > last[i] + COIL_SHORT_C
    f_loop = None if a is None or not x.supervisory or x.readback is None else x.readback.get(a)
    if f_loop is not None and a is not None:  # the site's loop runs the fan: only its range is known
        u_lo, u_hi = loop_supply_range(f_loop, low[a], high[a], d_t, floor, cap, load)
    else:
        u_lo, u_hi = supply_range(refs, i, a, None if a is None else out[a], temp, d_t, floor, cap, load)
    if f_loop is None and a is not None and u_hi < low[i] + SUPPLY_HEADROOM_C:
        # the supply air (nearly) cannot hold the zone alone: no less airflow, and more when it cannot or
        # when the zone is already past the hot margin (a load step or a lagged reading would find no
        # supply left: on held-out z2-fans a zone held at minimum airflow with 12.5 C supply air rose
        # 0.7 C in one step and reached 1.26 C above its band); not for a short coil, whose supply
        # setpoint at the floor is not what it delivers: its water steps below (both levers at once,
        # from one noisy reading, took d's zone on z1-sensors 1.4 C down in a step); and no step of air
        # at all, even where the supply air cannot hold the zone, while the coil's water steps or is held
        # on its safe side (one lever at a time: d's 27 C zone on z1-sensors, short coil, supply setpoint
        # at its floor, read 27.94 C for a true 27.56, got +0.18 airflow with 1.2 K colder water in the
        # same step and fell to 25.16 C, 0.84 C below its band, in two steps)
        step = s.rate_limit_fraction * (high[a] - low[a])
        hot = temp > t_band.high - m and not short
        water = e.coil_hold or (short and temp > cap)  # the coil's water steps or is held (coil_water)
        more = last[a] + step if (u_hi < low[i] or hot) and not water else last[a]
        out[a] = min(max(out[a], more), high[a])
        u_lo, u_hi = supply_range(refs, i, a, out[a], temp, d_t, floor, cap, load)
    out[i] = min(max(out[i], u_lo), u_hi)  # the hot side wins if the two cannot both hold
    # the coil is short: past the hot margin its water setpoint steps towards its safe side; once it has,
    # it holds (no move away from it) until the zone is back at its band centre (a policy undoing the step
    # as soon as the coil caught up made the zone cycle into a hand-off)
    centre = 0.5 * (t_band.low + t_band.high)
    stepping = short and temp > cap
    e.coil_hold = bool(stepping or (e.coil_hold and temp > centre))
    if e.coil_hold:
        coil_water(out, refs, lay, stepping, s.fallback_tuning.ramp_fraction, low, high)
    out = [clip_float(v, lo, hi) for v, lo, hi in zip(out, low, high, strict=True)]
    names = c.action_names
    ovs = [
        override(names, j, _ENVELOPE, want[j], out[j])
        for j in range(len(out))
        if abs(out[j] - want[j]) > 1e-9
    ]
    return Verdict(setpoints=np.array(out), overrides=ovs)
