"""The loaded artefact: ``<dest>/manifest.json`` + safetensors weights, verified, and the policies it
generates.

Loading verifies the manifest (:mod:`policy_artefact.validation`), every listed file's sha256 and every
tensor shape before anything is served. Writing is :mod:`policy_artefact.writer`. See FORMAT.md.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import safetensors.numpy

from policy_artefact.architecture import MainPolicySpec
from policy_artefact.errors import ArtefactError, SpecInputError
from policy_artefact.ids import HYPERNET_FILE, MANIFEST, sha256_hex
from policy_artefact.manifest import Manifest, Var
from policy_artefact.numpy_runtime import MainPolicy, NumpyHyperNetwork, normalise_spec
from policy_artefact.plant_context import context_map
from policy_artefact.previous_action import previous_action_map
from policy_artefact.validation import parse_manifest


@dataclass(frozen=True)
class GeneratedPolicy:
    """A main policy generated for one (mu, psi), with the artefact's observation/action mappings."""

    theta: np.ndarray
    policy: MainPolicy
    mu: dict[str, float]
    psi: dict[str, float]
    obs_mean: np.ndarray
    obs_inv_std: np.ndarray
    act_low: np.ndarray
    act_high: np.ndarray
    artefact_hash: str

    def normalise_obs(self, obs_phys: np.ndarray) -> np.ndarray:
        return ((np.asarray(obs_phys, dtype=np.float32) - self.obs_mean) * self.obs_inv_std).astype(
            np.float32, copy=False
        )

    def action_normalised(self, obs_phys: np.ndarray) -> np.ndarray:
        """Physical observation vector (manifest order) -> mean action clipped to [-1, 1]."""
        return np.clip(self.policy.mean(self.normalise_obs(obs_phys)), -1.0, 1.0)

    def action(self, obs_phys: np.ndarray) -> np.ndarray:
        """Physical observation vector (manifest order) -> physical actions (manifest order), float64."""
        a = self.action_normalised(obs_phys).astype(np.float64)
        return self.act_low + (a + 1.0) * 0.5 * (self.act_high - self.act_low)


def _bounds(variables: list[Any], key: str) -> np.ndarray:
    return np.array([getattr(v, key) for v in variables], dtype=np.float64)


@dataclass(frozen=True, eq=False)
class Artefact:
    """A verified artefact. Per-artefact constants (names, bound arrays, the previous-action and
    plant-context maps) are cached properties derived from :attr:`manifest`, computed once on first use; an
    artefact is compared and hashed by identity, so it can key a cache of what callers derive from it."""

    path: Path
    manifest: Manifest
    spec: MainPolicySpec
    hypernet: NumpyHyperNetwork
    version_hash: str  # sha256 of manifest.json, which pins every file's sha256
    files: dict[str, str] = field(default_factory=dict)

    @cached_property
    def family(self) -> str:
        return self.manifest.family

    @cached_property
    def obs_names(self) -> list[str]:
        return [v.name for v in self.manifest.observations]

    @cached_property
    def previous_actions(self) -> dict[str, str]:
        """observation name -> action name of the previous-action inputs (policy_artefact.previous_action)."""
        return previous_action_map(self.manifest.observations)

    @cached_property
    def plant_context(self) -> dict[str, str]:
        """observation name -> plant parameter of the plant-context inputs (policy_artefact.plant_context)."""
        return context_map(self.manifest.observations)

    @cached_property
    def action_names(self) -> list[str]:
        return [v.name for v in self.manifest.actions]

    @cached_property
    def mu_names(self) -> list[str]:
        return [v.name for v in self.manifest.mu]

    @cached_property
    def psi_names(self) -> list[str]:
        return [v.name for v in self.manifest.psi]

    @cached_property
    def obs_low(self) -> np.ndarray:
        return _bounds(self.manifest.observations, "low")

    @cached_property
    def obs_high(self) -> np.ndarray:
        return _bounds(self.manifest.observations, "high")

    @cached_property
    def act_low(self) -> np.ndarray:
        return _bounds(self.manifest.actions, "low")

    @cached_property
    def act_high(self) -> np.ndarray:
        return _bounds(self.manifest.actions, "high")

    @cached_property
    def act_conservative(self) -> np.ndarray:
        return _bounds(self.manifest.actions, "conservative")

    @cached_property
    def mu_low(self) -> np.ndarray:
        return _bounds(self.manifest.mu, "low")

    @cached_property
    def mu_high(self) -> np.ndarray:
        return _bounds(self.manifest.mu, "high")

    @cached_property
    def psi_low(self) -> np.ndarray:
        return _bounds(self.manifest.psi, "low")

    @cached_property
    def psi_high(self) -> np.ndarray:
        return _bounds(self.manifest.psi, "high")

    @cached_property
    def obs_mean(self) -> np.ndarray:
        return np.array(self.manifest.normalisation.obs_mean, dtype=np.float32)

    @cached_property
    def obs_inv_std(self) -> np.ndarray:
        return (1.0 / np.array(self.manifest.normalisation.obs_std, dtype=np.float64)).astype(np.float32)

    @property
    def artefact_version(self) -> str:
        return self.manifest.artefact_version

    @property
    def site(self) -> str | None:
        """The site of a site artefact (family ``<base>@<site>``), else None."""
        block = self.manifest.site
        return block.site if block else None

    @property
    def context_bounds(self) -> dict[str, tuple[float, float]]:
        """plant parameter -> (low, high) of the plant-context inputs (empty: the artefact reads none)."""
        by_name = {o.name: o for o in self.manifest.observations}
        return {par: (by_name[o].low, by_name[o].high) for o, par in self.plant_context.items()}

    @property
    def base_family(self) -> str:
        """The task family this artefact controls: its own family, or a site artefact's base family.
        Anything keyed on the family letter (plant, units, roles) uses this, never :attr:`family`."""
        block = self.manifest.site
        return block.base_family if block else self.family

    @property
    def scene_path(self) -> Path | None:
        """A site artefact's calibrated scene (a verified file of the artefact), else None."""
        block = self.manifest.site
        return self.path / block.scene_file if block else None

    def _vector(self, values: Any, names: list[str], what: str) -> np.ndarray:
        if not isinstance(values, Mapping):
            raise SpecInputError(f"{what} must be an object with keys {names}", what)
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise SpecInputError(
                f"{what} has unknown name(s) {unknown}; expected {names}", f"{what}.{unknown[0]}"
            )
        missing = [n for n in names if n not in values]
        if missing:
            raise SpecInputError(f"{what} is missing {missing}; expected {names}", f"{what}.{missing[0]}")
        out = np.empty(len(names), dtype=np.float64)
        for i, n in enumerate(names):
            x = values[n]
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(float(x)):
                raise SpecInputError(f"{what}.{n} must be a finite number, got {x!r}", f"{what}.{n}")
            out[i] = float(x)
        return out

    def check_spec(self, mu: Any, psi: Any) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Validate names/finiteness (raises :class:`SpecInputError`); return the vectors and a list of
        human-readable envelope violations (empty when (mu, psi) lies inside the trained envelope)."""
        mu_v = self._vector(mu, self.mu_names, "mu")
        psi_v = self._vector(psi, self.psi_names, "psi")
        outside = []
        sections: tuple[tuple[str, np.ndarray, np.ndarray, np.ndarray, list[Var]], ...] = (
            ("mu", mu_v, self.mu_low, self.mu_high, self.manifest.mu),
            ("psi", psi_v, self.psi_low, self.psi_high, self.manifest.psi),
        )
        for what, vec, lo, hi, vars_ in sections:
            for i, v in enumerate(vars_):
                if not lo[i] - 1e-9 <= vec[i] <= hi[i] + 1e-9:
                    outside.append(
                        f"{what}.{v.name}={vec[i]:g} {v.unit} is outside the trained envelope "
                        f"[{lo[i]:g}, {hi[i]:g}]"
                    )
        return mu_v, psi_v, outside

    def envelope_violations(self, mu: Any, psi: Any) -> list[str]:
        return self.check_spec(mu, psi)[2]

    def generate(self, mu: Any, psi: Any) -> GeneratedPolicy:
        """Generate the main policy for ``mu``/``psi`` (name -> physical value). Extrapolation is not refused
        here (callers decide, see :meth:`envelope_violations`)."""
        mu_v, psi_v, _ = self.check_spec(mu, psi)
        theta = self.hypernet.generate(
            normalise_spec(mu_v, self.mu_low, self.mu_high),
            normalise_spec(psi_v, self.psi_low, self.psi_high),
        )
        return self.policy_from_theta(
            theta,
            dict(zip(self.mu_names, mu_v.tolist(), strict=True)),
            dict(zip(self.psi_names, psi_v.tolist(), strict=True)),
        )

    def policy_from_theta(
        self, theta: np.ndarray, mu: dict[str, float], psi: dict[str, float]
    ) -> GeneratedPolicy:
        return GeneratedPolicy(
            theta=theta,
            policy=MainPolicy(theta, self.spec),
            mu=mu,
            psi=psi,
            obs_mean=self.obs_mean,
            obs_inv_std=self.obs_inv_std,
            act_low=self.act_low,
            act_high=self.act_high,
            artefact_hash=self.version_hash,
        )


def load_artefact(path: str | os.PathLike[str]) -> Artefact:
    """Load and fully verify an artefact folder; raise :class:`ArtefactError` naming the bad file."""
    path = Path(path)
    mpath = path / MANIFEST
    try:
        raw = mpath.read_bytes()
    except FileNotFoundError:
        raise ArtefactError(f"{path}: {MANIFEST} is missing", MANIFEST) from None
    except OSError as exc:
        raise ArtefactError(f"{path}: cannot read {MANIFEST}: {exc}", MANIFEST) from None
    try:
        doc = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ArtefactError(f"{path}: {MANIFEST} is not valid JSON: {exc}", MANIFEST) from None
    manifest = parse_manifest(doc)
    tensors: dict[str, dict[str, np.ndarray]] = {}
    for name, digest in manifest.files.items():
        try:
            data = (path / name).read_bytes()
        except FileNotFoundError:
            raise ArtefactError(f"{path}: file {name} listed in the manifest is missing", name) from None
        if sha256_hex(data) != digest.lower():
            raise ArtefactError(f"{path}: file {name} does not match its sha256 in the manifest", name)
        if name.endswith(".safetensors"):
            try:
                tensors[name] = safetensors.numpy.load(data)
            except Exception as exc:
                raise ArtefactError(f"{path}: {name} is not a valid safetensors file: {exc}", name) from None
    spec = manifest.main_policy.spec(len(manifest.observations), len(manifest.actions))
    try:
        hyper = NumpyHyperNetwork.from_tensors(tensors[HYPERNET_FILE])
    except ValueError as exc:
        raise ArtefactError(f"{path}: {HYPERNET_FILE}: {exc}", HYPERNET_FILE) from None
    hcfg = manifest.hypernetwork
    expected = {
        "n_mu": len(manifest.mu),
        "n_psi": len(manifest.psi),
        "n_params": spec.n_params,
        "embed_dim": hcfg.embed_dim,
        "hidden": tuple(hcfg.hidden),
    }
    for k, v in expected.items():
        if getattr(hyper, k) != v:
            raise ArtefactError(
                f"{path}: {HYPERNET_FILE} has {k}={getattr(hyper, k)}, the manifest implies {v}",
                HYPERNET_FILE,
            )
    return Artefact(
        path=path,
        manifest=manifest,
        spec=spec,
        hypernet=hyper,
        version_hash=sha256_hex(raw),
        files=dict(manifest.files),
    )
