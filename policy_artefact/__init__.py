"""The artefact contract between ``offline`` (writer) and ``service`` (reader): format, verification and the
numpy runtime that generates and runs main policies. See FORMAT.md.

It needs numpy, safetensors and pydantic only, never torch: the service installs and serves without it. The
torch training modules that produce the weights live in :mod:`offline.common.hypernet`.

Modules by concern: :mod:`~policy_artefact.ids` (family ids, file names, sha256), :mod:`~policy_artefact.errors`,
:mod:`~policy_artefact.manifest` (the typed manifest), :mod:`~policy_artefact.validation` (JSON -> manifest,
refusals naming the field), :mod:`~policy_artefact.artefact` (the loaded artefact),
:mod:`~policy_artefact.writer` with :mod:`~policy_artefact.atomic_io` (atomic writing).
"""

from policy_artefact.architecture import MainPolicySpec
from policy_artefact.artefact import Artefact, GeneratedPolicy, load_artefact
from policy_artefact.errors import ArtefactError, SpecInputError
from policy_artefact.ids import SITE_PATTERN, site_family_id, split_family_id, validate_site_name
from policy_artefact.manifest import SCHEMA_VERSION, Manifest, ManifestDraft
from policy_artefact.numpy_runtime import MainPolicy, NumpyHyperNetwork, normalise_spec
from policy_artefact.validation import parse_manifest
from policy_artefact.writer import write_artefact

__all__ = [
    "SCHEMA_VERSION",
    "SITE_PATTERN",
    "Artefact",
    "ArtefactError",
    "GeneratedPolicy",
    "MainPolicy",
    "MainPolicySpec",
    "Manifest",
    "ManifestDraft",
    "NumpyHyperNetwork",
    "SpecInputError",
    "load_artefact",
    "normalise_spec",
    "parse_manifest",
    "site_family_id",
    "split_family_id",
    "validate_site_name",
    "write_artefact",
]
