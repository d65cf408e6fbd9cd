"""The artefact manifest (``manifest.json``, schema version 1) as typed models.

:class:`ManifestDraft` is what a build states (``offline.manifest`` builds one); :class:`Manifest` is what
lies on disk: the draft plus what the writer fills in (``schema_version``, ``created_at``, ``files``) and
the provenance sections it defaults. Types and per-object rules (finite bounds, ``low < high``, a
conservative value inside its bounds, a site id) are checked here, cross-section rules (names unique, a
previous action that is an action, one normalisation entry per observation, the site block against the
family id and ``files``) by the model validators. Every section allows extra keys (unknown ones are kept,
so the JSON round-trips unchanged); :meth:`Section.as_json` gives a section back as the JSON held.
:mod:`policy_artefact.validation` turns a refusal into an :class:`~policy_artefact.errors.ArtefactError`
naming the field. The JSON Schema (:meth:`Manifest.model_json_schema`) is in FORMAT.md.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from policy_artefact.architecture import MainPolicySpec
from policy_artefact.ids import HYPERNET_FILE, plain_file_name, split_family_id
from policy_artefact.manifest_provenance import (
    Build,
    Evaluation,
    Executor,
    RewardForm,
    Seeds,
    SpecPoint,
    TrainedEnvelope,
)
from policy_artefact.manifest_types import (
    FieldError,
    Finite,
    Layers,
    Name,
    Positive,
    PositiveInt,
    Section,
    positive,
)
from policy_artefact.plant_context import AIRFLOW, NOMINAL_KEYS
from policy_artefact.plant_context import PARAMETERS as CONTEXT_PARAMETERS

__all__ = [
    "SCHEMA_VERSION",
    "Action",
    "Build",
    "CpnSection",
    "Evaluation",
    "Executor",
    "FieldError",
    "HypernetworkSection",
    "MainPolicySection",
    "Manifest",
    "ManifestDraft",
    "MuEstimator",
    "MuExtrapolation",
    "Normalisation",
    "Observation",
    "RewardForm",
    "Section",
    "Seeds",
    "SiteBlock",
    "Sla",
    "SpecPoint",
    "TrainedEnvelope",
    "Var",
]

SCHEMA_VERSION = 1
VARIABLE_SECTIONS = ("observations", "actions", "mu", "psi")


# ---------------------------------------------------------------------------------------------------------
# variables


class Var(Section):
    """One entry of ``mu``/``psi`` (the trained envelope) and the base of observations and actions."""

    name: Name
    unit: str
    low: Finite
    high: Finite
    description: str = ""

    @model_validator(mode="after")
    def _bounds(self) -> Var:
        if not self.high > self.low:
            raise FieldError("", "{field}: high must exceed low")
        return self

    def clip(self, value: float) -> float:
        """``value`` inside ``[low, high]``."""
        return min(self.high, max(self.low, float(value)))


class Observation(Var):
    """An input of the main policy; physical bounds the safety layer checks readings against. A
    previous-action input names its action (:mod:`policy_artefact.previous_action`), a plant-context input
    its plant parameter and nominal rule (:mod:`policy_artefact.plant_context`)."""

    previous_action: str | None = Field(None, description="the action whose last value this input is")
    plant_parameter: str | None = Field(None, description="the identified plant parameter this input is")
    nominal_design_airflow: Finite | None = Field(
        None, description="kg/s: the nominal rule of airflow_per_it_kw (over the zone's IT design load)"
    )
    nominal_value: Finite | None = Field(None, description="the nominal value of another plant parameter")

    @model_validator(mode="after")
    def _nominal_rule(self) -> Observation:
        par = self.plant_parameter
        if par is None:
            return self
        if par not in CONTEXT_PARAMETERS:
            raise FieldError("plant_parameter", f"{{field}}={par!r} is not one of {list(CONTEXT_PARAMETERS)}")
        key = NOMINAL_KEYS[par]
        nominal = self.nominal
        if nominal is None:
            raise FieldError(key, f"{{field}} is missing: the nominal rule of a {par} input")
        if par == AIRFLOW and nominal <= 0.0:
            raise FieldError(key, "{field} must be positive (kg/s)")
        if par != AIRFLOW and not self.low <= nominal <= self.high:
            raise FieldError(
                key, f"{{field}}={nominal:g} must lie in its trained range [{self.low}, {self.high}]"
            )
        return self

    @property
    def nominal(self) -> float | None:
        """The nominal rule's number of a plant-context input (None: not one, or no rule)."""
        if self.plant_parameter == AIRFLOW:
            return self.nominal_design_airflow
        return self.nominal_value if self.plant_parameter is not None else None


class Action(Var):
    """A main-policy output: actuator limits and the conservative (safe) value of the fallback."""

    conservative: Finite

    @model_validator(mode="after")
    def _conservative_inside(self) -> Action:
        x = self.conservative
        if not self.low <= x <= self.high:
            raise FieldError("conservative", f"{{field}}={x:g} outside [{self.low:g}, {self.high:g}]")
        return self


def _unique_names(section: str, items: list[Var]) -> None:
    seen: set[str] = set()
    for i, v in enumerate(items):
        if v.name in seen:
            raise FieldError(f"{section}[{i}].name", f"{{field}} {v.name!r} repeats: names must be unique")
        seen.add(v.name)


# ---------------------------------------------------------------------------------------------------------
# sections


class Sla(Section):
    """SLA half-bands around the psi setpoints; a band a family's control roles name may be an extra key."""

    temperature_band: Positive = Field(description="C")
    humidity_band: Positive | None = Field(None, description="%RH")

    @model_validator(mode="after")
    def _extra_bands_positive(self) -> Sla:
        for k, v in (self.model_extra or {}).items():
            try:
                positive(v)
            except FieldError as exc:
                raise FieldError(k, exc.template) from None
        return self

    @cached_property
    def by_name(self) -> dict[str, float]:
        """name -> half-band, extra bands included (computed once: the safety layer reads it every step)."""
        return {k: float(v) for k, v in self.as_json().items() if v is not None}

    def band(self, name: str) -> float | None:
        """The half-band called ``name`` (a role's name), None when the SLA has none."""
        return self.by_name.get(name)


class Normalisation(Section):
    """The main policy sees ``(obs_phys - obs_mean) / obs_std``, one entry per observation."""

    obs_mean: list[Finite]
    obs_std: list[Positive]
    spec: str | None = None
    action: str | None = None


class MainPolicySection(Section):
    hidden: Layers
    activation: str = "tanh"

    def spec(self, obs_dim: int, act_dim: int) -> MainPolicySpec:
        return MainPolicySpec.from_manifest(obs_dim, act_dim, self.as_json())


class HypernetworkSection(Section):
    embed_dim: PositiveInt
    hidden: Layers


class CpnSection(Section):
    hidden: Layers
    file: str | None = None


class SiteBlock(Section):
    """A site artefact's provenance: base family, site and the calibrated scene file it trained on."""

    base_family: Name
    site: Name
    scene_file: Name = Field(description="a plain file name of the artefact, listed in files")
    scene_sha256: Name | None = Field(None, description="the scene file's sha256 (the writer fills it in)")


class MuExtrapolation(Section):
    """A site's identified IT parameter that rests on data not reaching where it is stated: `quantity`
    (``workload_utilisation`` or ``server_inlet_temperature``) was logged over [`low`, `high`] only."""

    parameter: Name
    quantity: Name
    low: Finite
    high: Finite


class MuEstimator(Section):
    """How the service estimates ``server_units`` from telemetry: ``P_IT = n (P_idle + (P_peak - P_idle) u)``.
    A site artefact's line is its identified IT model; `extrapolated` marks the parts of it the trend log did
    not reach (the service's ratio model then uses only telemetry inside the logged range)."""

    kind: Literal["linear_power"]
    idle_kw_per_unit: Finite
    peak_kw_per_unit: Finite
    extrapolated: list[MuExtrapolation] = Field(default_factory=list)

    def logged_utilisation(self) -> tuple[float, float] | None:
        """The utilisation range the idle floor rests on, when it is marked extrapolated (else None)."""
        for e in self.extrapolated:
            if e.quantity == "workload_utilisation":
                return (e.low, e.high)
        return None

    @model_validator(mode="after")
    def _ordered(self) -> MuEstimator:
        if not 0 <= self.idle_kw_per_unit < self.peak_kw_per_unit:
            raise FieldError("", "{field} needs 0 <= idle_kw_per_unit < peak_kw_per_unit")
        return self


# ---------------------------------------------------------------------------------------------------------
# the manifest


class ManifestDraft(Section):
    """What a build states; the writer adds ``schema_version``, ``created_at``, ``files`` (and the defaults
    of the provenance sections). Field order is the JSON's key order."""

    family: Name = Field(description="a task family (a..e) or a site artefact's <base>@<site>")
    artefact_version: str
    title: str = ""
    objective: str | None = None
    operator_objective: str = ""
    observations: list[Observation] = Field(min_length=1)
    actions: list[Action] = Field(min_length=1)
    mu: list[Var] = Field(min_length=1, description="the trained envelope of the plant parameters")
    psi: list[Var] = Field(min_length=1, description="the trained envelope of the operator targets")
    sla: Sla
    trained_envelope: TrainedEnvelope | None = None
    normalisation: Normalisation
    main_policy: MainPolicySection
    hypernetwork: HypernetworkSection
    cpn: CpnSection | None = None
    reward_form: RewardForm = Field(default_factory=RewardForm)
    seeds: Seeds = Field(default_factory=Seeds)
    timings: dict[str, Finite] = Field(default_factory=dict, description="stage -> seconds")
    evaluation: Evaluation = Field(default_factory=Evaluation)
    teacher: dict[str, Any] | None = None
    build: Build | None = None
    library_versions: dict[str, str] | None = None
    site: SiteBlock | None = Field(None, description="only and always in a site artefact")
    mu_estimator: MuEstimator | None = None
    control_roles: dict[str, str] | None = Field(
        None, description="role -> name overrides of policy_artefact.fallback_law.DEFAULT_ROLES"
    )

    @field_validator("family")
    @classmethod
    def _family_id(cls, family: str) -> str:
        try:
            split_family_id(family)
        except ValueError as exc:
            raise FieldError("", f"{{field}} {family!r}: {exc}") from None
        return family

    @model_validator(mode="after")
    def _consistent(self) -> ManifestDraft:
        for section in VARIABLE_SECTIONS:
            _unique_names(section, getattr(self, section))
        actions = [a.name for a in self.actions]
        for o in self.observations:
            if o.previous_action is not None and o.previous_action not in actions:
                raise FieldError(
                    f"observations.{o.name}.previous_action",
                    f"{{field}}={o.previous_action!r} is not one of the actions {sorted(actions)}",
                )
        n = len(self.observations)
        for key in ("obs_mean", "obs_std"):
            if len(getattr(self.normalisation, key)) != n:
                raise FieldError(
                    f"normalisation.{key}", f"{{field}} must list {n} numbers (one per observation)"
                )
        try:
            self.main_policy.spec(n, len(self.actions))
        except (TypeError, ValueError) as exc:
            raise FieldError("main_policy", f"{{field}} is invalid: {exc}") from None
        self._site_matches_family()
        return self

    def _site_matches_family(self) -> None:
        """A family ``<base>@<site>`` carries a ``site`` block naming its base family, site and scene file;
        a plain family carries none."""
        family, block = self.family, self.site
        base, site = split_family_id(family)
        if block is None:
            if site is not None:
                raise FieldError(
                    "site",
                    f"{{field}}: family {family!r} is a site artefact and needs a site block "
                    "{base_family, site, scene_file, scene_sha256}",
                )
            return
        if site is None:
            raise FieldError(
                "site",
                f"{{field}}: only a site family '<base>@<site>' carries a site block; family is {family!r}",
            )
        for k, want in (("base_family", base), ("site", site)):
            if getattr(block, k) != want:
                raise FieldError(
                    f"site.{k}", f"{{field}} is {getattr(block, k)!r}, the family id {family!r} says {want!r}"
                )
        if not plain_file_name(block.scene_file):
            raise FieldError(
                "site.scene_file", f"{{field}} {block.scene_file!r} must be a plain file name of the artefact"
            )

    def to_json(self) -> dict[str, Any]:
        """The manifest as JSON: the keys given (in field order, extras last); absent sections left out."""
        return {k: v for k, v in self.as_json().items() if v is not None}


class Manifest(ManifestDraft):
    """A complete schema-1 manifest: what :func:`policy_artefact.load_artefact` accepts."""

    reward_form: RewardForm
    seeds: Seeds
    timings: dict[str, Finite] = Field(description="stage -> seconds")
    evaluation: Evaluation
    library_versions: dict[str, str] = Field(description="python and library versions of the build")
    schema_version: int = Field(description=f"{SCHEMA_VERSION} (the writer sets it)")
    created_at: str = Field(description="ISO-8601 UTC")
    files: dict[str, str] = Field(description="every file of the artefact but manifest.json -> its sha256")

    @model_validator(mode="before")
    @classmethod
    def _supported(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            raise FieldError("", "manifest must be a JSON object")
        version = data.get("schema_version")
        if version != SCHEMA_VERSION or isinstance(version, bool):
            raise FieldError(
                "schema_version",
                f"manifest schema_version {version!r} is not supported (this service reads {SCHEMA_VERSION})",
            )
        return data

    @field_validator("files")
    @classmethod
    def _files(cls, files: dict[str, str]) -> dict[str, str]:
        for name, digest in files.items():
            if not plain_file_name(name):
                raise FieldError(f"[{name!r}]", f"artefact file name {name!r} is not allowed", file=name)
            if len(digest) != 64 or any(c not in "0123456789abcdefABCDEF" for c in digest):
                raise FieldError(f"[{name!r}]", "{field} must be a sha256 hex digest", file=name)
        if HYPERNET_FILE not in files:
            raise FieldError("", f"{{field}} must list {HYPERNET_FILE} with its sha256")
        return files

    @model_validator(mode="after")
    def _scene_pinned(self) -> Manifest:
        """A site artefact's scene is one of its files, pinned by ``files`` like any other."""
        block = self.site
        if block is None:
            return self
        if block.scene_sha256 is None:
            raise FieldError("site.scene_sha256", "{field} is missing")
        scene = block.scene_file
        if scene not in self.files:
            raise FieldError("site.scene_file", f"{{field}} {scene!r} is not listed in files")
        if block.scene_sha256.lower() != self.files[scene].lower():
            raise FieldError("site.scene_sha256", f"{{field}} does not match files[{scene!r}]")
        return self
