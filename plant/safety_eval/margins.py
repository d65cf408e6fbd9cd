"""``safety-eval --margins``: the fallback law's loop margins on each plant, from the plant's measured step
response and the law's transfer function (:func:`policy_artefact.fallback_transfer.supply_transfer`)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from plant.controllers import FallbackController
from plant.core import STEPS_PER_DAY, DCManager
from plant.safety_eval.cases import Case
from plant.spec import get_family
from policy_artefact.fallback_law import FallbackTuning
from policy_artefact.fallback_transfer import supply_transfer


def step_response(case: Case, steps: int = 48, delta_c: float = 1.0, start_day: int = 180) -> np.ndarray:
    """Measured response of the *sensed* zone temperature to a supply-setpoint step of ``delta_c`` (C per C),
    sample k = the reading the controller gets k steps after the step was applied (so it contains the
    one-step transport of the control loop and any sensor lag). Two identical scenes (same seed, load and
    weather; 125 servers, setpoint 24.5 C, full airflow) differ only by the step, so the difference is
    the plant's own response."""
    fs = get_family(case.family)
    psi = {"temperature_setpoint": 24.5}
    if "humidity_setpoint" in fs.psi_names:
        psi["humidity_setpoint"] = 55.0
    sim = DCManager(
        case.family,
        [{"server_units": 125.0}] * 2,
        [psi] * 2,
        days=3.0,
        start_day=start_day,
        variant=case.variant or None,
    )
    for i in range(2):
        sim.reset_one(i, np.random.default_rng(11))
    ctl = FallbackController(fs)
    iz = fs.obs_names.index("zone_air_temperature")
    for _ in range(STEPS_PER_DAY):  # settle both scenes under the fallback (identical actions)
        a = ctl.act_batch(sim.physical_obs(), sim.psi_arrays)
        a[1] = a[0]
        sim.set_actions(a)
        sim.step()
    held = a[0].copy()
    out = []
    for _ in range(steps):
        act = np.stack([held, held])
        act[1, ctl.layout.supply] += delta_c
        sim.set_actions(act)
        sim.step()
        o = sim.physical_obs()
        out.append((o[1, iz] - o[0, iz]) / delta_c)
    return np.array(out)


def loop_margins(response: np.ndarray, tuning: FallbackTuning | None = None) -> dict[str, float]:
    """Gain margin (x) and phase margin (deg) of the fallback law's velocity PI around a plant given by its
    measured step response (see :func:`step_response`): L(z) = C(z) P(z), C the law's
    (:func:`supply_transfer`), P from the response's impulse samples (the last one held as a tail)."""
    h = np.diff(np.r_[0.0, response])  # impulse response, sample k >= 1 (index 0 = one step after)
    w = np.linspace(1e-3, np.pi, 4000)
    z = np.exp(1j * w)
    k = np.arange(1, h.size + 1)
    p = (h[None, :] * z[:, None] ** (-k[None, :])).sum(axis=1)
    loop = supply_transfer(z, tuning) * p
    mag, ph = np.abs(loop), np.unwrap(np.angle(loop))
    ph_deg = np.degrees(ph)
    gm = np.inf
    cross = np.flatnonzero(np.diff(np.sign(ph_deg + 180.0)) != 0)
    if cross.size:
        gm = float(1.0 / mag[cross[0]])
    pm = np.inf
    unity = np.flatnonzero(np.diff(np.sign(mag - 1.0)) != 0)
    if unity.size:
        pm = float(180.0 + ph_deg[unity[0]])
    return {
        "static_gain": float(response[-1]),
        "first_step": float(response[0]),
        "gain_margin": gm,
        "phase_margin_deg": pm,
    }


def margins_table(chosen: Sequence[Case]) -> str:
    """Measured plant (first-step and settled gain) and the fallback law's margins, per variant; beside them
    the margins the pre-issue-10 positional PI (kp 1.5, ki 0.3 per step) would have on the same plant."""
    old = FallbackTuning(gain=0.3, damping=1.5)
    head = f"{'variant':<22}{'held-out':<9}{'1st step':>9}{'settled':>9}{'GM x':>7}{'PM deg':>8}{'old GM':>8}{'old PM':>8}"
    lines = [head, "-" * len(head)]
    for c in chosen:
        r = step_response(c)
        m, o = loop_margins(r), loop_margins(r, old)
        lines.append(
            f"{c.name:<22}{'yes' if c.heldout else '':<9}{m['first_step']:>9.2f}{m['static_gain']:>9.2f}"
            f"{m['gain_margin']:>7.2f}{m['phase_margin_deg']:>8.0f}{o['gain_margin']:>8.2f}{o['phase_margin_deg']:>8.0f}"
        )
    return "\n".join(lines)
