"""Held-out specifications and the closed-loop episode runner every method is evaluated with.

Held-out specs: the fixed list in ``heldout.yaml`` followed by seeded random draws, all strictly inside the
envelope (``MARGIN`` of each range from its bounds) and off the 5 x 5 training grid (at least
``MIN_GRID_DIST`` of one range from every grid point, L-inf in normalised units). Every method runs the
same episodes: env ``(spec, seed)`` starts from ``np.random.default_rng(seed)`` (start day, workload,
initial state) — the seeding of ``plant.baselines.evaluate_constant``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import yaml

from offline.common.types import Spec, draw_interior, make_grid
from offline.stages.simulate import EpisodeResult
from plant.core import DCManager
from plant.group import plant_kwargs
from plant.spec import FAMILIES, FamilySpec

HELDOUT_FILE = Path(__file__).with_name("heldout.yaml")
MARGIN = 0.02
MIN_GRID_DIST = 0.05
RANDOM_SEED = 6060  # + family index


class Controller(Protocol):
    """A batched controller: physical observations (n, obs_dim) -> physical actions (n, act_dim)."""

    def reset(self, sim: DCManager) -> None: ...

    def act(self, sim: DCManager, obs: np.ndarray) -> np.ndarray: ...

    def set_spec(self, i: int, spec: Spec) -> None: ...


def _unit(fam: FamilySpec, spec: Spec) -> np.ndarray:
    vars_ = (*fam.mu, *fam.psi)
    lo = np.array([v.low for v in vars_])
    hi = np.array([v.high for v in vars_])
    return (spec.vector() - lo) / (hi - lo)


def grid_distance(fam: FamilySpec, spec: Spec, grid: Sequence[Spec]) -> float:
    """Smallest L-inf distance (normalised units) from ``spec`` to a grid point."""
    u = _unit(fam, spec)
    return float(min(np.abs(u - _unit(fam, g)).max() for g in grid))


def inside(fam: FamilySpec, spec: Spec, margin: float = MARGIN) -> bool:
    u = _unit(fam, spec)
    return bool(np.all(u >= margin - 1e-9) and np.all(u <= 1.0 - margin + 1e-9))


def fixed_specs(fam: FamilySpec) -> list[Spec]:
    data = yaml.safe_load(HELDOUT_FILE.read_text())
    out = []
    for j, row in enumerate(data["common"]):
        mu = {"server_units": float(row["server_units"])}
        psi = {"temperature_setpoint": float(row["temperature_setpoint"])}
        if "humidity_setpoint" in fam.psi_names:
            psi["humidity_setpoint"] = float(data["c_humidity_setpoint"][j])
        out.append(Spec.make(mu, psi))
    return out


def random_specs(fam: FamilySpec, n: int, exclude: Sequence[Spec], seed: int | None = None) -> list[Spec]:
    """``n`` seeded draws inside the envelope, off the grid and apart from ``exclude`` (>= MIN_GRID_DIST)."""
    rng = np.random.default_rng(RANDOM_SEED + list(FAMILIES).index(fam.name) if seed is None else seed)
    grid = make_grid(fam, 5, 5)
    taken = list(exclude)
    out: list[Spec] = []
    while len(out) < n:
        s = draw_interior(fam, rng, MARGIN)
        if not inside(fam, s) or grid_distance(fam, s, grid) < MIN_GRID_DIST:
            continue
        if taken and grid_distance(fam, s, taken) < MIN_GRID_DIST / 2:
            continue
        taken.append(s)
        out.append(s)
    return out


def heldout_specs(
    fam: FamilySpec, n_fixed: int, n_random: int, extra_grid: Sequence[Spec] = ()
) -> list[Spec]:
    """The evaluation's held-out specs: ``n_fixed`` from the file, then ``n_random`` seeded draws. Fixed
    specs closer than MIN_GRID_DIST to ``extra_grid`` (an artefact's own grid/validation specs) are
    dropped and replaced by further draws, which avoid ``extra_grid`` too."""
    fixed = fixed_specs(fam)[:n_fixed]
    if extra_grid:
        fixed = [s for s in fixed if grid_distance(fam, s, extra_grid) >= MIN_GRID_DIST]
    n = n_random + n_fixed - len(fixed)
    drawn: list[Spec] = []
    pool = random_specs(fam, n + 64, fixed)
    for s in pool:
        if len(drawn) == n:
            break
        if not extra_grid or grid_distance(fam, s, extra_grid) >= MIN_GRID_DIST:
            drawn.append(s)
    return [*fixed, *drawn]


@dataclass(kw_only=True)
class Rollout(EpisodeResult):
    """Per-env episode aggregates (length n) with their specs and seeds, and optional per-step traces (T, n)."""

    specs: list[Spec]
    seeds: list[int]
    traces: dict[str, np.ndarray] | None = None
    out_of_band: np.ndarray | None = None  # share of steps with the zone out of its SLA band (per env)

    def rows(self, ew: float, ww: float) -> list[dict[str, Any]]:
        return [
            {"spec": s.key(), "seed": int(sd), **self.row(i, ew, ww)}
            for i, (s, sd) in enumerate(zip(self.specs, self.seeds, strict=True))
        ]


Event = tuple[int, int, Callable[[DCManager, Any], None]]  # (step, env, fn(sim, controller))

TRACE_KEYS = ("zone_air_temperature", "temperature_violation", "pue", "hvac_power", "it_power")


def simulate(
    fam: FamilySpec,
    specs: Sequence[Spec],
    seeds: Sequence[int],
    days: float,
    controller: Controller,
    events: Sequence[Event] = (),
    trace: bool = False,
    start_day: int | None = None,
    plant: str = "nominal",
) -> Rollout:
    """Run one episode per ``(specs[i], seeds[i])`` in one batched plant under ``controller``, on
    ``plant`` (``plant.group``: "nominal", a variant name or a scene path)."""
    if len(specs) != len(seeds):
        raise ValueError("need one seed per spec")
    sim = DCManager(
        fam,
        [s.mu_dict for s in specs],
        [s.psi_dict for s in specs],
        days=days,
        start_day=start_day,
        **plant_kwargs(plant, fam.name),
    )
    for i, sd in enumerate(seeds):
        sim.reset_one(i, np.random.default_rng(int(sd)))
    controller.reset(sim)
    n = sim.n
    acc = {k: np.zeros(n) for k in ("tv", "hv", "mae", "hvac", "water", "it", "tmax", "oob")}
    tr: dict[str, list[np.ndarray]] = {k: [] for k in TRACE_KEYS}
    by_step: dict[int, list[tuple[int, Callable]]] = {}
    for step, i, fn in events:
        by_step.setdefault(int(step), []).append((i, fn))
    for t in range(sim.episode_steps):
        for _i, fn in by_step.get(t, []):
            fn(sim, controller)
        a = np.asarray(controller.act(sim, sim.physical_obs()), dtype=np.float64)
        sim.set_actions(a)
        m = sim.step()
        acc["tv"] += m["temperature_violation"]
        acc["hv"] += m["humidity_violation"]
        acc["mae"] += np.abs(m["temperature_error"])
        acc["hvac"] += m["hvac_energy"]
        acc["water"] += m["water"]
        acc["it"] += m["it_energy"]
        acc["tmax"] = np.maximum(acc["tmax"], m["temperature_violation"])
        acc["oob"] += (m["temperature_violation"] > 0.0) | (m["humidity_violation"] > 0.0)
        if trace:
            for k in TRACE_KEYS:
                tr[k].append(m[k].copy())
    T = sim.episode_steps
    return Rollout(
        specs=list(specs),
        seeds=[int(s) for s in seeds],
        temperature_violation=acc["tv"] / T,
        humidity_violation=acc["hv"] / T,
        temperature_mae=acc["mae"] / T,
        max_temperature_violation=acc["tmax"],
        hvac_energy=acc["hvac"],
        water=acc["water"],
        it_energy=acc["it"],
        steps=T,
        traces={k: np.stack(v) for k, v in tr.items()} if trace else None,
        out_of_band=acc["oob"] / T,
    )


def episodes(specs: Sequence[Spec], seeds: Sequence[int]) -> tuple[list[Spec], list[int]]:
    """The cross product specs x seeds, spec-major."""
    return [s for s in specs for _ in seeds], [int(sd) for _ in specs for sd in seeds]
