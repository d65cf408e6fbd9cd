"""Specification points, the training grid, the boundary set and held-out specs of a task family.

A spec is a pair ``(mu, psi)`` of named physical values (``mu``: dynamics, e.g. installed servers; ``psi``:
SLA, e.g. the temperature setpoint). Its embedding vector ``e`` is ``[mu..., psi...]`` in physical units, in
the order of the family's ``mu_names`` then ``psi_names``; the hypernetwork's normalisation lives in the
artefact manifest, so everything in ``offline/`` passes physical values.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from plant.spec import FamilySpec, Var

Log = Callable[[str], None]  # where progress lines go (``print`` by default)


@dataclass(frozen=True)
class Spec:
    """One ``(mu, psi)`` point, values in physical units, keys in the family's name order."""

    mu: tuple[tuple[str, float], ...]
    psi: tuple[tuple[str, float], ...]

    @classmethod
    def make(cls, mu: Mapping[str, float], psi: Mapping[str, float]) -> Spec:
        return cls(tuple((k, float(v)) for k, v in mu.items()), tuple((k, float(v)) for k, v in psi.items()))

    @property
    def mu_dict(self) -> dict[str, float]:
        return dict(self.mu)

    @property
    def psi_dict(self) -> dict[str, float]:
        return dict(self.psi)

    def vector(self) -> np.ndarray:
        return np.array([v for _, v in self.mu] + [v for _, v in self.psi], dtype=np.float64)

    def key(self) -> str:
        return ",".join(f"{k}={v:g}" for k, v in (*self.mu, *self.psi))

    def as_dict(self) -> dict[str, Any]:
        return {"mu": self.mu_dict, "psi": self.psi_dict}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Spec:
        return cls.make(d["mu"], d["psi"])

    def __str__(self) -> str:  # pragma: no cover - cosmetic
        return self.key()


def _levels(var: Var, n: int) -> list[float]:
    if n < 1:
        raise ValueError(f"grid needs at least one level for {var.name}")
    if n == 1:
        return [0.5 * (var.low + var.high)]
    return [float(x) for x in np.linspace(var.low, var.high, n)]


def _halton(i: int, base: int) -> float:
    f, r = 1.0, 0.0
    while i > 0:
        f /= base
        r += f * (i % base)
        i //= base
    return r


_PRIMES = (2, 3, 5, 7, 11, 13)


def _design(vars_: Sequence[Var], n: int) -> list[dict[str, float]]:
    """``n`` points over the box of ``vars_``: a linspace for one dimension; for several, the box corners
    (when ``n`` allows) plus Halton interior points, so the grid keeps ``n`` points instead of ``n**d``."""
    if len(vars_) == 1:
        v = vars_[0]
        return [{v.name: x} for x in _levels(v, n)]
    corners = list(itertools.product(*[(v.low, v.high) for v in vars_]))
    pts: list[tuple[float, ...]] = []
    if n >= len(corners):
        pts.extend(corners)
    i = 1
    while len(pts) < n:
        u = [_halton(i, _PRIMES[j]) for j in range(len(vars_))]
        if len(pts) == len(corners) and n == len(corners) + 1:
            u = [0.5] * len(vars_)
        pts.append(tuple(v.low + uj * (v.high - v.low) for v, uj in zip(vars_, u, strict=True)))
        i += 1
    return [{v.name: float(x) for v, x in zip(vars_, p, strict=True)} for p in pts]


def make_grid(family: FamilySpec, n_mu: int = 5, n_psi: int = 5) -> list[Spec]:
    """The training grid ``mu x psi`` (``n_mu * n_psi`` specs)."""
    mus = _design(family.mu, n_mu)
    psis = _design(family.psi, n_psi)
    return [Spec.make(m, p) for m in mus for p in psis]


def boundary_set(family: FamilySpec) -> list[Spec]:
    """``<mu_min, mu_max> x <psi_min, psi_max>`` (paper eq. for e_bound): 4 specs."""
    mus = [{v.name: v.low for v in family.mu}, {v.name: v.high for v in family.mu}]
    psis = [{v.name: v.low for v in family.psi}, {v.name: v.high for v in family.psi}]
    return [Spec.make(m, p) for m in mus for p in psis]


def draw_interior(family: FamilySpec, rng: np.random.Generator, margin: float) -> Spec:
    """One uniformly random spec at least ``margin`` (a fraction of each range) inside the envelope,
    rounded to a readable resolution (whole servers, 0.01 of other units)."""
    vars_ = (*family.mu, *family.psi)
    u = rng.uniform(margin, 1.0 - margin, size=len(vars_))
    vals = [v.low + ui * (v.high - v.low) for v, ui in zip(vars_, u, strict=True)]
    vals = [round(x) if v.unit == "servers" else round(x, 2) for v, x in zip(vars_, vals, strict=True)]
    nm = len(family.mu)
    return Spec.make(
        {v.name: x for v, x in zip(family.mu, vals[:nm], strict=True)},
        {v.name: x for v, x in zip(family.psi, vals[nm:], strict=True)},
    )


def random_interior(
    family: FamilySpec, n: int, seed: int, exclude: Sequence[Spec] = (), margin: float = 0.02
) -> list[Spec]:
    """``n`` uniformly random specs strictly inside the envelope and not on ``exclude`` (held-out specs,
    and the ablation's "w/o boundary" scoring specs)."""
    rng = np.random.default_rng(seed)
    ex = {s.key() for s in exclude}
    out: list[Spec] = []
    while len(out) < n:
        s = draw_interior(family, rng, margin)
        if s.key() not in ex:
            ex.add(s.key())
            out.append(s)
    return out


def spec_matrix(specs: Sequence[Spec]) -> np.ndarray:
    return np.stack([s.vector() for s in specs]) if specs else np.zeros((0, 0))
