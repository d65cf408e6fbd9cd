"""A batch of scenes spread over several plants (domain randomisation): one `DCManager` per plant.

Training over the plant variants (issue 11) needs a vectorised batch whose envs run on different scenes:
airflow per kW, thermal capacity, idle floor, inlet sensitivity and sensors differ per env. `DCManager`
keeps one scene per batch (its parameters feed one kernel call), so `PlantGroup` holds one manager per
distinct plant and maps the batch's env index `i` to (manager, row). It offers the part of the
`DCManager` interface that `plant.vec_env.PlantVecEnv` uses (`n`, `mu`, `psi`, `psi_arrays`, `set_mu`,
`set_psi`, `reset_one`, `set_actions`, `step`, `done`, `physical_obs`), so a vec env over a group is an
ordinary SB3 `VecEnv`.

A plant reference is `"nominal"` (the family's own scene), a shipped variant name (`plant.variants()`), a
mixture of the training variants `"mix:<k>"` (`plant.variants.mixture_overlay`) or a scene YAML path (e.g. a calibrated site scene from `python -m plant identify --out`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from plant.core import DCManager
from plant.spec import FamilySpec, SpecError, get_family
from policy_artefact.plant_context import PARAMETERS as CONTEXT_PARAMETERS

NOMINAL = "nominal"


def plant_kwargs(ref: str, family: str) -> dict[str, Any]:
    """`DCManager` keyword arguments for one plant reference (SpecError naming it if unknown)."""
    if ref == NOMINAL:
        return {}
    if ref.endswith((".yaml", ".yml")):
        if not Path(ref).is_file():
            raise SpecError(f"plant {ref!r}: no such scene file")
        return {"scene": ref}
    from plant.variants import mixture_scene, parse_mixture, variant_scene

    k = parse_mixture(ref)
    if k is not None:
        return {"scene": mixture_scene(k, family)}
    return {"scene": variant_scene(ref, family)}  # SpecError lists the shipped variants


class PlantGroup:
    """`n` scenes of one family; env `i` runs on plant `plants[i]` (see the module docstring)."""

    def __init__(
        self,
        family: str | FamilySpec,
        mus: Sequence[Any],
        psis: Sequence[Any],
        plants: Sequence[str],
        days: float = 1.0,
        **sim_kwargs: Any,
    ) -> None:
        self.spec = family if isinstance(family, FamilySpec) else get_family(family)
        if not (len(mus) == len(psis) == len(plants)) or len(mus) == 0:
            raise SpecError(
                f"need as many mu, psi and plant entries (got {len(mus)}, {len(psis)}, {len(plants)}), at least one"
            )
        self.n = len(mus)
        self.plants = [str(p) for p in plants]
        self.names = list(dict.fromkeys(self.plants))  # distinct plants, first-use order
        self.rows = [np.array([i for i, p in enumerate(self.plants) if p == name]) for name in self.names]
        self.sims = [
            DCManager(
                self.spec,
                [mus[i] for i in rows],
                [psis[i] for i in rows],
                days=days,
                **sim_kwargs,
                **plant_kwargs(name, self.spec.name),
            )
            for name, rows in zip(self.names, self.rows, strict=True)
        ]
        # env i -> (manager k, row j within it)
        self._where = [(0, 0)] * self.n
        for k, rows in enumerate(self.rows):
            for j, i in enumerate(rows):
                self._where[int(i)] = (k, j)
        self.days = float(days)
        self.episode_steps = self.sims[0].episode_steps

    # spec and reset ---------------------------------------------------------------------------------------
    @property
    def mu(self) -> list[dict[str, float]]:
        return [self.sims[k].mu[j] for k, j in self._where]

    @property
    def psi(self) -> list[dict[str, float]]:
        return [self.sims[k].psi[j] for k, j in self._where]

    @property
    def psi_arrays(self) -> dict[str, np.ndarray]:
        return self._gather({k: s.psi_arrays[k] for k in self.spec.psi_names} for s in self.sims)

    def set_mu(self, i: int, mu: Any) -> None:
        k, j = self._where[i]
        self.sims[k].set_mu(j, mu)

    def set_psi(self, i: int, psi: Any) -> None:
        k, j = self._where[i]
        self.sims[k].set_psi(j, psi)

    def reset_one(self, i: int, rng: np.random.Generator) -> None:
        k, j = self._where[i]
        self.sims[k].reset_one(j, rng)

    # step ---------------------------------------------------------------------------------------------------
    def set_actions(self, act_phys: np.ndarray) -> None:
        a = np.asarray(act_phys, dtype=np.float64).reshape(self.n, len(self.spec.actions))
        for sim, rows in zip(self.sims, self.rows, strict=True):
            sim.set_actions(a[rows])

    def step(self) -> dict[str, np.ndarray]:
        return self._gather(sim.step() for sim in self.sims)

    def done(self) -> np.ndarray:
        out = np.zeros(self.n, dtype=bool)
        for sim, rows in zip(self.sims, self.rows, strict=True):
            out[rows] = sim.done()
        return out

    def physical_obs(self) -> np.ndarray:
        out = np.zeros((self.n, len(self.spec.observations)))
        for sim, rows in zip(self.sims, self.rows, strict=True):
            out[rows] = sim.physical_obs()
        return out

    def _gather(self, parts: Any) -> dict[str, np.ndarray]:
        """Per-manager dicts of arrays -> one dict of arrays in env order."""
        out: dict[str, np.ndarray] = {}
        for part, rows in zip(parts, self.rows, strict=True):
            for key, v in part.items():
                if key not in out:
                    out[key] = np.zeros(self.n, dtype=np.asarray(v).dtype)
                out[key][rows] = v
        return out


def context_bounds(
    family: FamilySpec, plants: Sequence[str], parameters: Sequence[str] = (CONTEXT_PARAMETERS[0],)
) -> dict[str, tuple[float, float]]:
    """plant parameter -> (low, high) of the plant-context observations `parameters` over `plants` at the
    family's mu extremes (policy_artefact.plant_context): the trained envelope of that input."""
    from plant.identify.parameters import mu_of_scene
    from plant.scene import load_scene

    servers = next((v for v in family.mu if v.name == "server_units"), None)
    if servers is None:
        return {}
    vals: dict[str, list[float]] = {p: [] for p in parameters}
    for ref in dict.fromkeys(plants):
        scene = plant_kwargs(ref, family.name).get("scene", family.scene)
        sc = load_scene(scene) if isinstance(scene, str | Path) else scene
        for units in (servers.low, servers.high):
            mu = mu_of_scene(sc, units).as_dict()
            for p in parameters:
                vals[p].append(mu[p])
    return {p: (min(v), max(v)) for p, v in vals.items()}


def spread(plants: Sequence[str], n: int, offset: int = 0) -> list[str]:
    """`n` plant entries cycling through `plants` from `offset` (each plant gets n // len or one more)."""
    if not plants:
        raise SpecError("need at least one plant")
    return [plants[(offset + i) % len(plants)] for i in range(n)]
