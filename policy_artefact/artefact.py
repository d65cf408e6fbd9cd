"""Artefact format (schema version 1): ``<dest>/manifest.json`` + safetensors weights.

Writing is atomic (temporary sibling folder, fsync, validate, swap by rename); loading verifies the schema,
every listed file's sha256 and every tensor shape before anything is served. See FORMAT.md.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import hashlib
import json
import math
import os
import re
import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import safetensors.numpy

from policy_artefact.architecture import MainPolicySpec
from policy_artefact.numpy_runtime import MainPolicy, NumpyHyperNetwork, normalise_spec
from policy_artefact.pins import PINS_FILE, pin
from policy_artefact.plant_context import AIRFLOW, NOMINAL_KEYS, context_map
from policy_artefact.plant_context import PARAMETERS as CONTEXT_PARAMETERS
from policy_artefact.previous_action import previous_action_map

SCHEMA_VERSION = 1
MANIFEST = "manifest.json"
HYPERNET_FILE = "hypernet.safetensors"
CPN_FILE = "cpn.safetensors"

REQUIRED_FIELDS = (
    "schema_version",
    "family",
    "artefact_version",
    "created_at",
    "observations",
    "actions",
    "mu",
    "psi",
    "sla",
    "normalisation",
    "main_policy",
    "hypernetwork",
    "reward_form",
    "seeds",
    "timings",
    "evaluation",
    "library_versions",
    "files",
)
# A site artefact (trained on one site's calibrated scene) is the family ``<base>@<site>``.
SITE_PATTERN = "[a-z0-9-]{1,40}"
BASE_FAMILY_PATTERN = "[a-z0-9][a-z0-9_-]{0,19}"
SITE_FIELDS = ("base_family", "site", "scene_file", "scene_sha256")
_SITE_RE = re.compile(SITE_PATTERN)
_BASE_RE = re.compile(BASE_FAMILY_PATTERN)
# Fields the writer fills in when the caller leaves them out.
_WRITER_DEFAULTS: dict[str, Any] = {"reward_form": {}, "seeds": {}, "timings": {}, "evaluation": {}}


class ArtefactError(Exception):
    """An artefact that is missing, malformed, tampered with or inconsistent; ``file`` names the culprit."""

    def __init__(self, message: str, file: str | None = None, field: str | None = None) -> None:
        super().__init__(message)
        self.file = file
        self.field = field  # the manifest field at fault, where one is (e.g. "site.scene_sha256")


class SpecInputError(ValueError):
    """A mu/psi mapping with unknown or missing names or non-finite values; ``field`` names the culprit."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


# ---------------------------------------------------------------------------------------------------------
# family ids


def validate_site_name(site: Any) -> str:
    """``site`` if it is a valid site id (``[a-z0-9-]{1,40}``), else :class:`ValueError` saying so."""
    if not isinstance(site, str) or not _SITE_RE.fullmatch(site):
        raise ValueError(
            f"site id {site!r} is invalid: expected {SITE_PATTERN} (lower-case letters, digits, '-')"
        )
    return site


def split_family_id(family: str) -> tuple[str, str | None]:
    """``"a"`` -> ``("a", None)``; ``"a@site-x"`` -> ``("a", "site-x")``. A malformed site family id raises
    :class:`ValueError` naming the part at fault."""
    if "@" not in family:
        return family, None
    base, _, site = family.partition("@")
    if not _BASE_RE.fullmatch(base):
        raise ValueError(f"the base family {base!r} before '@' is invalid: expected {BASE_FAMILY_PATTERN}")
    return base, validate_site_name(site)


def site_family_id(base_family: str, site: str) -> str:
    """The family id ``<base>@<site>`` of a site artefact (both parts validated)."""
    family = f"{base_family}@{site}"
    split_family_id(family)
    return family


# ---------------------------------------------------------------------------------------------------------
# validation


def _num(x: Any, where: str) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(float(x)):
        raise ArtefactError(f"manifest: {where} must be a finite number, got {x!r}", MANIFEST)
    return float(x)


def _vars(manifest: Mapping[str, Any], key: str, extra: tuple[str, ...] = ()) -> list[dict[str, Any]]:
    items = manifest[key]
    if not isinstance(items, list) or not items:
        raise ArtefactError(f"manifest: {key} must be a non-empty list", MANIFEST)
    seen: set[str] = set()
    for i, v in enumerate(items):
        if not isinstance(v, dict):
            raise ArtefactError(f"manifest: {key}[{i}] must be an object", MANIFEST)
        for k in ("name", "unit", "low", "high", *extra):
            if k not in v:
                raise ArtefactError(f"manifest: {key}[{i}] is missing {k!r}", MANIFEST)
        name = v["name"]
        if not isinstance(name, str) or not name or name in seen:
            raise ArtefactError(f"manifest: {key}[{i}].name must be a unique non-empty string", MANIFEST)
        seen.add(name)
        lo, hi = _num(v["low"], f"{key}.{name}.low"), _num(v["high"], f"{key}.{name}.high")
        if not hi > lo:
            raise ArtefactError(f"manifest: {key}.{name}: high must exceed low", MANIFEST)
        for k in extra:
            x = _num(v[k], f"{key}.{name}.{k}")
            if not lo <= x <= hi:
                raise ArtefactError(f"manifest: {key}.{name}.{k}={x:g} outside [{lo:g}, {hi:g}]", MANIFEST)
    return items


def validate_manifest(manifest: Any) -> None:
    """Raise :class:`ArtefactError` unless ``manifest`` is a complete, consistent schema-1 manifest."""
    if not isinstance(manifest, dict):
        raise ArtefactError("manifest must be a JSON object", MANIFEST)
    if manifest.get("schema_version") != SCHEMA_VERSION:
        raise ArtefactError(
            f"manifest schema_version {manifest.get('schema_version')!r} is not supported "
            f"(this service reads {SCHEMA_VERSION})",
            MANIFEST,
        )
    missing = [k for k in REQUIRED_FIELDS if k not in manifest]
    if missing:
        raise ArtefactError(f"manifest is missing required fields {missing}", MANIFEST)
    if not isinstance(manifest["family"], str) or not manifest["family"]:
        raise ArtefactError("manifest: family must be a non-empty string", MANIFEST, "family")
    obs = _vars(manifest, "observations")
    acts = _vars(manifest, "actions", extra=("conservative",))
    action_names = {a["name"] for a in acts}
    for o in obs:
        ref = o.get("previous_action")
        if ref is not None and ref not in action_names:
            raise ArtefactError(
                f"manifest: observations.{o['name']}.previous_action={ref!r} is not one of the actions "
                f"{sorted(action_names)}",
                MANIFEST,
            )
        par = o.get("plant_parameter")
        if par is not None:
            if par not in CONTEXT_PARAMETERS:
                raise ArtefactError(
                    f"manifest: observations.{o['name']}.plant_parameter={par!r} is not one of "
                    f"{list(CONTEXT_PARAMETERS)}",
                    MANIFEST,
                )
            key = NOMINAL_KEYS[par]
            nominal = _num(o.get(key), f"observations.{o['name']}.{key}")
            if par == AIRFLOW and nominal <= 0.0:
                raise ArtefactError(
                    f"manifest: observations.{o['name']}.{key} must be positive (kg/s)", MANIFEST
                )
            if par != AIRFLOW and not float(o["low"]) <= nominal <= float(o["high"]):
                raise ArtefactError(
                    f"manifest: observations.{o['name']}.{key}={nominal:g} must lie in its trained range "
                    f"[{o['low']}, {o['high']}]",
                    MANIFEST,
                )
    _vars(manifest, "mu")
    _vars(manifest, "psi")
    sla = manifest["sla"]
    if not isinstance(sla, dict) or "temperature_band" not in sla:
        raise ArtefactError("manifest: sla must be an object with temperature_band", MANIFEST)
    for k, v in sla.items():
        if _num(v, f"sla.{k}") <= 0:
            raise ArtefactError(f"manifest: sla.{k} must be positive", MANIFEST)
    norm = manifest["normalisation"]
    if not isinstance(norm, dict):
        raise ArtefactError("manifest: normalisation must be an object", MANIFEST)
    for k in ("obs_mean", "obs_std"):
        vals = norm.get(k)
        if not isinstance(vals, list) or len(vals) != len(obs):
            raise ArtefactError(f"manifest: normalisation.{k} must list {len(obs)} numbers", MANIFEST)
        for i, x in enumerate(vals):
            if _num(x, f"normalisation.{k}[{i}]") <= 0 and k == "obs_std":
                raise ArtefactError(f"manifest: normalisation.obs_std[{i}] must be positive", MANIFEST)
    for sec in ("main_policy", "hypernetwork"):
        if not isinstance(manifest[sec], dict) or "hidden" not in manifest[sec]:
            raise ArtefactError(f"manifest: {sec} must be an object with 'hidden'", MANIFEST)
    if "embed_dim" not in manifest["hypernetwork"]:
        raise ArtefactError("manifest: hypernetwork.embed_dim is required", MANIFEST)
    for sec, key in (("hypernetwork", "embed_dim"), ("hypernetwork", "hidden"), ("main_policy", "hidden")):
        v = manifest[sec][key]
        ints = v if isinstance(v, list) else [v]
        if not ints or not all(isinstance(x, int) and not isinstance(x, bool) and x > 0 for x in ints):
            raise ArtefactError(
                f"manifest: {sec}.{key} must be a positive integer (or a list of them), got {v!r}", MANIFEST
            )
    try:
        MainPolicySpec.from_manifest(len(obs), len(manifest["actions"]), manifest["main_policy"])
    except (TypeError, ValueError) as exc:
        raise ArtefactError(f"manifest: main_policy is invalid: {exc}", MANIFEST) from None
    est = manifest.get("mu_estimator")
    if est is not None:
        if not isinstance(est, dict) or est.get("kind") != "linear_power":
            raise ArtefactError("manifest: mu_estimator.kind must be 'linear_power'", MANIFEST)
        idle = _num(est.get("idle_kw_per_unit"), "mu_estimator.idle_kw_per_unit")
        peak = _num(est.get("peak_kw_per_unit"), "mu_estimator.peak_kw_per_unit")
        if not 0 <= idle < peak:
            raise ArtefactError("manifest: mu_estimator needs 0 <= idle_kw_per_unit < peak", MANIFEST)
    files = manifest["files"]
    if not isinstance(files, dict) or HYPERNET_FILE not in files:
        raise ArtefactError(f"manifest: files must list {HYPERNET_FILE} with its sha256", MANIFEST)
    for name, digest in files.items():
        _check_filename(name)
        if not isinstance(digest, str) or len(digest) != 64:
            raise ArtefactError(f"manifest: files[{name!r}] must be a sha256 hex digest", name)
    _validate_site(manifest)


def _validate_site(manifest: Mapping[str, Any]) -> None:
    """A family ``<base>@<site>`` carries a ``site`` block naming its base family, site and the calibrated
    scene it was trained on (a file of the artefact, pinned by ``files`` like any other); a plain family
    carries none."""
    family = manifest["family"]
    try:
        base, site = split_family_id(family)
    except ValueError as exc:
        raise ArtefactError(f"manifest: family {family!r}: {exc}", MANIFEST, "family") from None
    block = manifest.get("site")
    if block is None:
        if site is not None:
            raise ArtefactError(
                f"manifest: site: family {family!r} is a site artefact and needs a site block "
                f"{{{', '.join(SITE_FIELDS)}}}",
                MANIFEST,
                "site",
            )
        return
    if site is None:
        raise ArtefactError(
            f"manifest: site: only a site family '<base>@<site>' carries a site block; family is {family!r}",
            MANIFEST,
            "site",
        )
    if not isinstance(block, dict):
        raise ArtefactError(f"manifest: site must be an object with {list(SITE_FIELDS)}", MANIFEST, "site")
    for k in SITE_FIELDS:
        if not isinstance(block.get(k), str) or not block[k]:
            raise ArtefactError(f"manifest: site.{k} must be a non-empty string", MANIFEST, f"site.{k}")
    for k, want in (("base_family", base), ("site", site)):
        if block[k] != want:
            raise ArtefactError(
                f"manifest: site.{k} is {block[k]!r}, the family id {family!r} says {want!r}",
                MANIFEST,
                f"site.{k}",
            )
    scene = block["scene_file"]
    try:
        _check_filename(scene)
    except ArtefactError:
        raise ArtefactError(
            f"manifest: site.scene_file {scene!r} must be a plain file name of the artefact",
            MANIFEST,
            "site.scene_file",
        ) from None
    files = manifest["files"]
    if scene not in files:
        raise ArtefactError(
            f"manifest: site.scene_file {scene!r} is not listed in files", MANIFEST, "site.scene_file"
        )
    if block["scene_sha256"].lower() != str(files[scene]).lower():
        raise ArtefactError(
            f"manifest: site.scene_sha256 does not match files[{scene!r}]", MANIFEST, "site.scene_sha256"
        )


def _check_filename(name: Any) -> None:
    if (
        not isinstance(name, str)
        or not name
        or name in (".", "..", MANIFEST)
        or "/" in name
        or "\\" in name
        or name.startswith(".")
    ):
        raise ArtefactError(f"artefact file name {name!r} is not allowed", str(name))


# ---------------------------------------------------------------------------------------------------------
# the loaded artefact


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


@dataclass
class Artefact:
    path: Path
    manifest: dict[str, Any]
    spec: MainPolicySpec
    hypernet: NumpyHyperNetwork
    version_hash: str  # sha256 of manifest.json, which pins every file's sha256
    files: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        m = self.manifest
        self.family: str = m["family"]
        self.obs_names = [v["name"] for v in m["observations"]]
        # observation name -> action name for the previous-action inputs (policy_artefact.previous_action)
        self.previous_actions = previous_action_map(m["observations"])
        # observation name -> plant parameter for the plant-context inputs (policy_artefact.plant_context)
        self.plant_context = context_map(m["observations"])
        self.action_names = [v["name"] for v in m["actions"]]
        self.mu_names = [v["name"] for v in m["mu"]]
        self.psi_names = [v["name"] for v in m["psi"]]
        self.obs_low = np.array([v["low"] for v in m["observations"]], dtype=np.float64)
        self.obs_high = np.array([v["high"] for v in m["observations"]], dtype=np.float64)
        self.act_low = np.array([v["low"] for v in m["actions"]], dtype=np.float64)
        self.act_high = np.array([v["high"] for v in m["actions"]], dtype=np.float64)
        self.act_conservative = np.array([v["conservative"] for v in m["actions"]], dtype=np.float64)
        self.mu_low = np.array([v["low"] for v in m["mu"]], dtype=np.float64)
        self.mu_high = np.array([v["high"] for v in m["mu"]], dtype=np.float64)
        self.psi_low = np.array([v["low"] for v in m["psi"]], dtype=np.float64)
        self.psi_high = np.array([v["high"] for v in m["psi"]], dtype=np.float64)
        norm = m["normalisation"]
        self.obs_mean = np.array(norm["obs_mean"], dtype=np.float32)
        self.obs_inv_std = (1.0 / np.array(norm["obs_std"], dtype=np.float64)).astype(np.float32)

    @property
    def artefact_version(self) -> str:
        return str(self.manifest["artefact_version"])

    @property
    def site(self) -> str | None:
        """The site of a site artefact (family ``<base>@<site>``), else None."""
        block = self.manifest.get("site")
        return str(block["site"]) if block else None

    @property
    def context_bounds(self) -> dict[str, tuple[float, float]]:
        """plant parameter -> (low, high) of the plant-context inputs (empty: the artefact reads none)."""
        by_name = {o["name"]: o for o in self.manifest["observations"]}
        return {
            par: (float(by_name[o]["low"]), float(by_name[o]["high"]))
            for o, par in self.plant_context.items()
        }

    @property
    def base_family(self) -> str:
        """The task family this artefact controls: its own family, or a site artefact's base family.
        Anything keyed on the family letter (plant, units, roles) uses this, never :attr:`family`."""
        block = self.manifest.get("site")
        return str(block["base_family"]) if block else self.family

    @property
    def scene_path(self) -> Path | None:
        """A site artefact's calibrated scene (a verified file of the artefact), else None."""
        block = self.manifest.get("site")
        return self.path / block["scene_file"] if block else None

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
        for what, vec, names, lo, hi, vars_ in (
            ("mu", mu_v, self.mu_names, self.mu_low, self.mu_high, self.manifest["mu"]),
            ("psi", psi_v, self.psi_names, self.psi_low, self.psi_high, self.manifest["psi"]),
        ):
            for i, n in enumerate(names):
                if not lo[i] - 1e-9 <= vec[i] <= hi[i] + 1e-9:
                    outside.append(
                        f"{what}.{n}={vec[i]:g} {vars_[i]['unit']} is outside the trained envelope "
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


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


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
        manifest = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ArtefactError(f"{path}: {MANIFEST} is not valid JSON: {exc}", MANIFEST) from None
    validate_manifest(manifest)
    tensors: dict[str, dict[str, np.ndarray]] = {}
    for name, digest in manifest["files"].items():
        fpath = path / name
        try:
            data = fpath.read_bytes()
        except FileNotFoundError:
            raise ArtefactError(f"{path}: file {name} listed in the manifest is missing", name) from None
        if _sha256(data) != digest.lower():
            raise ArtefactError(f"{path}: file {name} does not match its sha256 in the manifest", name)
        if name.endswith(".safetensors"):
            try:
                tensors[name] = safetensors.numpy.load(data)
            except Exception as exc:
                raise ArtefactError(f"{path}: {name} is not a valid safetensors file: {exc}", name) from None
    spec = MainPolicySpec.from_manifest(
        len(manifest["observations"]), len(manifest["actions"]), manifest["main_policy"]
    )
    try:
        hyper = NumpyHyperNetwork.from_tensors(tensors[HYPERNET_FILE])
    except ValueError as exc:
        raise ArtefactError(f"{path}: {HYPERNET_FILE}: {exc}", HYPERNET_FILE) from None
    hcfg = manifest["hypernetwork"]
    expected = {
        "n_mu": len(manifest["mu"]),
        "n_psi": len(manifest["psi"]),
        "n_params": spec.n_params,
        "embed_dim": int(hcfg["embed_dim"]),
        "hidden": tuple(int(h) for h in hcfg["hidden"]),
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
        version_hash=_sha256(raw),
        files=dict(manifest["files"]),
    )


# ---------------------------------------------------------------------------------------------------------
# atomic writing


def _write_synced(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):  # not every platform/filesystem allows fsync on a directory
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _tensor_dict(tensors: Mapping[str, Any]) -> dict[str, np.ndarray]:
    out = {}
    for k, v in tensors.items():
        if hasattr(v, "detach"):
            v = v.detach().cpu().contiguous().numpy()
        a = np.asarray(v)
        if a.dtype.kind == "f":
            a = a.astype(np.float32)
        out[str(k)] = np.ascontiguousarray(a)
    return out


_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux renameat2 RENAME_EXCHANGE); False when unsupported."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    at_fdcwd = -100
    rc = fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), _RENAME_EXCHANGE)
    return rc == 0


def _swap_into_place(tmp: Path, dest: Path) -> None:
    if not dest.exists():
        os.rename(tmp, dest)
        return
    if _exchange(tmp, dest):  # tmp now holds the old artefact
        shutil.rmtree(tmp, ignore_errors=True)
        return
    old = dest.with_name(f".{dest.name}.old-{os.getpid()}-{os.urandom(4).hex()}")
    os.rename(dest, old)
    try:
        os.rename(tmp, dest)
    except BaseException:
        os.rename(old, dest)
        raise
    shutil.rmtree(old, ignore_errors=True)


def library_versions(*modules: str) -> dict[str, str]:
    """``python`` and the ``__version__`` of each of ``modules`` that imports (the manifest's
    ``library_versions``). Default: numpy, safetensors and torch only when already loaded (what the
    writer itself depends on; serving never imports torch); the offline build names its own."""
    import importlib
    import platform
    import sys

    if not modules:
        modules = ("numpy", "safetensors", *(("torch",) if "torch" in sys.modules else ()))
    out = {"python": platform.python_version()}
    for mod in modules:
        with contextlib.suppress(Exception):
            out[mod] = importlib.import_module(mod).__version__
    return out


def write_artefact(
    dest: str | os.PathLike[str],
    manifest: Mapping[str, Any],
    tensors: Mapping[str, Mapping[str, Any]],
    extra_files: Mapping[str, bytes | os.PathLike[str]] | None = None,
) -> Artefact:
    """Write an artefact atomically and return it loaded from ``dest``.

    ``tensors`` maps a weights file (``"hypernet"`` or ``"hypernet.safetensors"``, optional ``"cpn"``) to
    a ``name -> array/tensor`` dict. The writer fills ``schema_version``, ``created_at`` (if absent),
    ``library_versions`` (if absent), empty ``reward_form``/``seeds``/``timings``/``evaluation`` (if absent),
    ``files`` and a site block's ``scene_sha256`` (if absent; the scene file comes in ``extra_files``). The folder is built as a hidden temporary sibling, fsynced, verified with
    :func:`load_artefact`, and only then swapped in; on any failure ``dest`` is untouched. The new
    manifest's hash is then pinned in ``artefact-pins.json`` beside ``dest`` (:mod:`policy_artefact.pins`).
    """
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.tmp-", dir=dest.parent))
    try:
        m = json.loads(json.dumps(dict(manifest)))  # deep copy + proves it is JSON-serialisable
        m["schema_version"] = SCHEMA_VERSION
        m.setdefault("created_at", datetime.now(UTC).isoformat(timespec="seconds"))
        m.setdefault("library_versions", library_versions())
        for k, v in _WRITER_DEFAULTS.items():
            m.setdefault(k, v)
        files: dict[str, str] = {}
        for key, tdict in tensors.items():
            fname = key if key.endswith(".safetensors") else f"{key}.safetensors"
            _check_filename(fname)
            data = safetensors.numpy.save(_tensor_dict(tdict))
            _write_synced(tmp / fname, data)
            files[fname] = _sha256(data)
        for fname, content in (extra_files or {}).items():
            _check_filename(fname)
            if fname in files:
                raise ArtefactError(f"extra file {fname} clashes with a weights file", fname)
            data = content if isinstance(content, bytes) else Path(content).read_bytes()
            _write_synced(tmp / fname, data)
            files[fname] = _sha256(data)
        m["files"] = files
        site = m.get("site")
        if isinstance(site, dict) and site.get("scene_file") in files:
            site.setdefault("scene_sha256", files[site["scene_file"]])
        _write_synced(tmp / MANIFEST, (json.dumps(m, indent=2) + "\n").encode())
        _fsync_dir(tmp)
        load_artefact(tmp)  # never swap in something the service would refuse
        _swap_into_place(tmp, dest)
        _fsync_dir(dest.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    art = load_artefact(dest)
    pin(dest.parent / PINS_FILE, {dest.name: art.version_hash})  # what we wrote is what we trust
    return art
