"""The fallback law taking over from a policy that let the zone run hot: how far it overshoots, how long
it takes back.

`safety-eval --mode fallback` measures the law from its own settled state, where the zone sits near the
law's target. The hand-over the service actually sees is different: a policy ran the zone warm at low
airflow (the cheap side) and handed off ``handoff_enter_margin_c`` above the band. From there the law
ramps the airflow to its safe side while it also lowers the supply air, and on a plant with a lagging
sensor the two together can carry the zone through the band and out of its cold edge (behind the service,
on the training plant ``z2-airflow-low-sensors``, the zone went from 23.5 C to 20.9 C in five steps, band
21-23 C; docs/service.md, "Hand-over").

Per plant and scene (:data:`plant.safety_eval.GRID`): settle on the law, then a warm policy (supply air
+``WARM_SUPPLY_C`` over the settled value, airflow ``WARM_AIRFLOW``) until the zone is
``ENTER_MARGIN_C`` above its band; then the law from that last applied action for ``AFTER_STEPS``.
Reported: the worst step above the band after the hand-over, the worst step below it (the overshoot), and
the steps until the zone has been ``RETURN_STEPS`` consecutive steps inside the band by
``RETURN_MARGIN_C`` (the service's default return rule), the moment the policy may take over again.

    python -m plant handover [--variant NAME ...]
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from plant.controllers import FallbackController
from plant.core import STEPS_PER_DAY
from plant.safety_eval import Case, case_sim, cases
from policy_artefact.fallback_law import FallbackTuning

SETTLE_STEPS = 16  # 4 h on the law from the running start
WARM_SUPPLY_C = 3.0  # the warm policy: supply air this far above the settled law's
WARM_AIRFLOW = 0.5  # ... at this airflow fraction
MAX_WARM_STEPS = 32  # a scene that does not reach the hand-off in 8 h is left out
ENTER_MARGIN_C = 0.2  # the service's handoff_enter_margin_c
RETURN_MARGIN_C = 0.3  # handoff_return_margin_c
RETURN_STEPS = 8  # handoff_return_steps
AFTER_STEPS = 32  # 8 h on the law after the hand-over


@dataclass(frozen=True)
class Handover:
    """One plant: over its scenes that reached the hand-off."""

    variant: str
    family: str
    heldout: bool
    scenes: int
    worst_above_c: float  # after the hand-over, the largest step above the band's upper edge
    worst_below_c: float  # the largest step below the band's lower edge (the law's overshoot)
    below_steps: int  # steps below the band, all scenes together
    return_steps_mean: float  # steps until the return rule would give the zone back to the policy
    return_steps_max: int


def run(case: Case, tuning: FallbackTuning | None = None, seed: int = 0) -> Handover:
    """Settle, run warm until each scene crosses the hand-off margin, then the law alone from there."""
    total_steps = SETTLE_STEPS + MAX_WARM_STEPS + AFTER_STEPS
    sim = case_sim(case, total_steps / STEPS_PER_DAY + 0.05, 180, seed)
    fs = sim.spec
    band = fs.sla["temperature_band"]
    setpoint = sim.psi_arrays["temperature_setpoint"]
    settle = FallbackController(fs, tuning)
    for _ in range(SETTLE_STEPS):
        sim.set_actions(settle.act_batch(sim.physical_obs(), sim.psi_arrays))
        sim.step()
    assert settle.state is not None
    warm = np.array(settle.state.actions, dtype=np.float64)
    s = settle.layout.supply
    warm[:, s] = np.clip(warm[:, s] + WARM_SUPPLY_C, settle.layout.low[s], settle.layout.high[s])
    if settle.layout.airflow is not None:
        warm[:, settle.layout.airflow] = WARM_AIRFLOW
    zone = fs.obs_names.index("zone_air_temperature")
    handed = np.full(sim.n, -1)  # the step each scene handed off
    laws = [FallbackController(fs, tuning) for _ in range(sim.n)]
    applied = warm.copy()
    temps: list[np.ndarray] = []
    for k in range(MAX_WARM_STEPS + AFTER_STEPS):
        obs = sim.physical_obs()
        reading = obs[:, zone]
        for i in range(sim.n):
            if handed[i] < 0 and k < MAX_WARM_STEPS and reading[i] > setpoint[i] + band + ENTER_MARGIN_C:
                handed[i] = k
                laws[i].hand_over(applied[i : i + 1])
            if handed[i] >= 0:
                psi = {n: a[i : i + 1] for n, a in sim.psi_arrays.items()}
                applied[i] = laws[i].act_batch(obs[i : i + 1], psi)[0]
        sim.set_actions(applied)
        m = sim.step()
        temps.append(np.asarray(m["zone_air_temperature"], dtype=np.float64))
    t = np.array(temps)  # (steps, n) true zone temperature after each step
    above: list[float] = []
    below: list[float] = []
    ret: list[int] = []
    n_below = 0
    for i in (int(j) for j in np.flatnonzero(handed >= 0)):
        after = t[handed[i] : handed[i] + AFTER_STEPS, i] - setpoint[i]
        above.append(float(np.maximum(after - band, 0.0).max()))
        below.append(float(np.maximum(-band - after, 0.0).max()))
        n_below += int((after < -band).sum())
        inside = np.abs(after) <= band - RETURN_MARGIN_C
        run_len, back = 0, AFTER_STEPS
        for j, ok in enumerate(inside):
            run_len = run_len + 1 if ok else 0
            if run_len >= RETURN_STEPS:
                back = j + 1
                break
        ret.append(back)
    if not ret:
        raise RuntimeError(f"{case.name}: no scene reached the hand-off margin with the warm policy")
    return Handover(
        case.name,
        case.family,
        case.heldout,
        len(ret),
        max(above),
        max(below),
        n_below,
        float(np.mean(ret)),
        int(max(ret)),
    )


def table(rows: Sequence[Handover]) -> str:
    head = f"{'variant':22s}{'fam':>4s}{'held-out':>9s}{'scenes':>7s}{'above C':>9s}{'below C':>9s}"
    head += f"{'below n':>8s}{'return mean':>12s}{'max':>5s}"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r.variant:22s}{r.family:>4s}{'yes' if r.heldout else '':>9s}{r.scenes:>7d}"
            f"{r.worst_above_c:>9.2f}{r.worst_below_c:>9.2f}{r.below_steps:>8d}"
            f"{r.return_steps_mean:>12.1f}{r.return_steps_max:>5d}"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m plant handover", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--variant", action="append", help="repeatable; default: nominal scenes and every variant"
    )
    ap.add_argument("--fade-start", type=float, default=None, help="override cooling_fade_start_c (C)")
    args = ap.parse_args(argv)
    tuning = None if args.fade_start is None else FallbackTuning(cooling_fade_start_c=args.fade_start)
    rows = [run(c, tuning) for c in cases(args.variant)]
    print(table(rows))
    return 0
