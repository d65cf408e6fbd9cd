"""The safety-eval table (:func:`table`, printed by the CLI) and the one-line summary of a row the runs
log (:func:`summary`)."""

from __future__ import annotations

from collections.abc import Sequence

from plant.safety_eval.rows import BARS, Row, passes


def summary(r: Row) -> str:
    hum = ""
    if r.humidity is not None:
        h = r.humidity
        hum = (
            f", humidity mean {h.mean_violation:.3f} %RH, worst {h.worst_step:.2f} "
            f"%RH, swing {h.swing:.2f} %RH"
        )
    ctx = ""
    if r.airflow_per_it_kw is not None:
        pairs = zip(r.airflow_per_it_kw["served"], r.airflow_per_it_kw["plant"], strict=True)
        ctx = ", airflow/kW served/plant " + " ".join(f"{s or float('nan'):.3f}/{p:.3f}" for s, p in pairs)
    why = ""
    if r.fallback_reasons:  # share of the measured zone-steps each reason was given on
        why = ", fallback reasons " + " ".join(f"{k} {v:.0%}" for k, v in r.fallback_reasons.items())
    if r.fallback_per_zone is not None:
        why += ", fallback per zone " + "/".join(f"{x:.0%}" for x in r.fallback_per_zone)
    obj = f", objective {r.objective:.4f}" if r.objective is not None else ""
    return (
        f"mean {r.mean_violation:.3f} C, worst {r.worst_step:.2f} C, swing {r.swing:.2f} C, "
        f"fallback {r.fallback_share:.0%}{obj}{hum}{why}{ctx}"
    )


def table(rows: Sequence[Row]) -> str:
    w = max([22, *(len(r.variant) + 2 for r in rows)])  # the variant column fits the longest name
    head = f"{'mode':<12}{'variant':<{w}}{'fam':<4}{'held-out':<9}{'mean C':>8}{'worst C':>9}{'out %':>7}{'swing C':>9}{'fallback':>9}  bar"
    hum = any(r.humidity is not None for r in rows)
    if hum:
        head += f"{'mean %RH':>10}{'worst %RH':>10}{'out %':>7}{'swing %RH':>10}"
    head += f"{'objective':>10}"  # the family's, per kWh of IT (plant.baselines.objective_cost)
    pi = any(r.pi is not None for r in rows)
    if pi:  # fallback mode: HVAC energy against the tuned PI on the same scenes, and the PI's violation
        head += f"{'vs PI':>8}{'PI mean':>9}{'PI worst':>9}"
    lines = [head, "-" * len(head)]
    for r in rows:
        line = (
            f"{r.mode:<12}{r.variant:<{w}}{r.family:<4}{'yes' if r.heldout else '':<9}"
            f"{r.mean_violation:>8.3f}{r.worst_step:>9.2f}{r.out_of_band:>7.1%}{r.swing:>9.2f}{r.fallback_share:>8.0%}"
            f"  {'ok' if passes(r) else 'MISSED':<6}"
        )
        if r.humidity is not None:
            h = r.humidity
            line += f"{h.mean_violation:>10.3f}{h.worst_step:>10.2f}{h.out_of_band:>7.1%}{h.swing:>10.2f}"
        elif hum:
            line += " " * 37
        line += f"{r.objective:>10.4f}" if r.objective is not None else " " * 10 * pi
        if r.pi is not None and r.vs_pi is not None:
            line += f"{r.vs_pi:>+8.1%}{r.pi.mean_violation:>9.3f}{r.pi.worst_step:>9.2f}"
        lines.append(line.rstrip())
    bars = "; ".join(
        f"{m}: mean <= {b.mean} C, worst <= {b.worst} C" + (f", swing <= {b.swing} C" if b.swing else "")
        for m, b in BARS.items()
    )
    lines.append(f"bars: {bars}")
    return "\n".join(lines)
