"""Synthetic zone telemetry from known plant parameters, for the online mu estimator's tests.

The room is the plant's two-node heat balance with the air node quasi-steady (its ~30 s time constant is
far below a 15-minute sample):

    0          = f_air P + F f^3 + K (T_m - T_a) + G (T_out - T_a) - m f c_p (T_a - T_s)
    C_m dT_m/dt = (1 - f_air) P - K (T_m - T_a)

integrated in 60 s substeps, with server power P = (a + b u)(1 + s max(0, T_a - T_knee)). Every 15 minutes
the "BMS" reports, as the emulator does, the IT power averaged over the step just ended with the
utilisation of that step, the zone, supply and outdoor temperatures at the sample time; the airflow fraction
served for the step just ended is the action history.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from policy_artefact.plant_mu import CP_SUPPLY_AIR, INLET_REFERENCE_C

STEP = 900.0
SUB = 60.0


@dataclass(frozen=True)
class Room:
    idle_kw: float = 60.0  # a: IT power at u = 0 below the knee
    dynamic_kw: float = 60.0  # b
    sensitivity: float = 0.0  # s, 1/K above the knee
    knee: float = 20.0
    m_design: float = 25.0  # kg/s
    fan_kw: float = 15.0
    g_env: float = 0.68  # kW/K
    c_mass: float = 60000.0  # kJ/K
    k_mass: float = 40.0  # kW/K
    f_air: float = 0.6
    supply_c: float = 17.0  # centre of the supply-air excitation

    def truth(self) -> dict[str, float]:
        """mu as policy_artefact.plant_mu defines it (the IT terms at the reference inlet)."""
        lift = 1.0 + self.sensitivity * max(0.0, INLET_REFERENCE_C - self.knee)
        d = (self.idle_kw + self.dynamic_kw) * lift
        return {
            "it_design_load": d,
            "airflow_per_it_kw": self.m_design / d,
            "thermal_capacity": self.c_mass / 1000.0,
            "inlet_sensitivity": 100.0 * (self.idle_kw + self.dynamic_kw) * self.sensitivity / d,
            "idle_fraction": self.idle_kw * lift / d,
        }


class RoomSim:
    """The room stepped 15 minutes at a time under given setpoints (a closed loop can drive it)."""

    def __init__(self, room: Room, t0: float = 1.7e9) -> None:
        self.room, self.t0, self.t = room, t0, t0
        self.tm = self.ta = 24.0

    def step(self, flow: float, supply: float, u: float, t_out: float) -> dict[str, float]:
        """Run `flow` and `supply` for one step; the sample at its end (IT power averaged over it)."""
        r, p_sum = self.room, 0.0
        for _ in range(int(STEP / SUB)):
            g = r.m_design * flow * CP_SUPPLY_AIR
            p = (r.idle_kw + r.dynamic_kw * u) * (1 + r.sensitivity * max(0.0, self.ta - r.knee))
            fan = r.fan_kw * flow**3
            self.ta = (r.f_air * p + fan + r.k_mass * self.tm + r.g_env * t_out + g * supply) / (
                r.k_mass + r.g_env + g
            )
            self.tm += SUB * ((1 - r.f_air) * p - r.k_mass * (self.tm - self.ta)) / r.c_mass
            p_sum += p
        self.t += STEP
        return {"t": self.t, "it_power": p_sum / (STEP / SUB), "util": u, "zone": self.ta, "supply": supply,
                "outdoor": t_out, "airflow": flow}  # fmt: skip


def load(hours: float, rng: np.random.Generator) -> float:
    """Diurnal utilisation with noise."""
    u = 0.62 + 0.2 * math.cos(2 * math.pi * (hours % 24 - 15) / 24) + rng.normal(0, 0.03)
    return float(np.clip(u, 0.3, 0.95))


def outdoor(hours: float) -> float:
    return 27.0 + 4.0 * math.sin(2 * math.pi * (hours % 24 - 9) / 24)


def simulate(
    room: Room, days: float, seed: int, excite: bool = True, t0: float = 1.7e9
) -> dict[str, np.ndarray]:
    """Samples every 15 minutes: t, it_power, util, zone, supply, outdoor, airflow (served for the step ending
    at t). `excite=False`: a flat load, fixed airflow and supply air (nothing to identify from)."""
    rng = np.random.default_rng(seed)
    n = int(days * 86400 / STEP)
    sim = RoomSim(room, t0)
    rows = []
    flow, supply, hold = 0.6, room.supply_c, 0
    for i in range(n):
        hours = STEP * i / 3600.0
        if excite and hold <= 0:  # PRBS-like holds of 1-3 h on the served airflow and the supply air
            flow = float(rng.choice([0.5, 0.6, 0.7, 0.8]))
            supply = room.supply_c + float(rng.choice([-1.0, 0.0, 1.0]))
            hold = int(rng.integers(4, 13))
        hold -= 1
        u = load(hours, rng) if excite else 0.6
        rows.append(sim.step(flow, supply, u, outdoor(hours) if excite else 27.0))
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}
