"""The artefact contract between ``offline`` (writer) and ``service`` (reader): format, verification and the
numpy runtime that generates and runs main policies. See FORMAT.md.

It needs numpy and safetensors only, never torch: the service installs and serves without it. The torch
training modules that produce the weights live in :mod:`offline.common.hypernet`.
"""

from policy_artefact.architecture import MainPolicySpec
from policy_artefact.artefact import (
    SCHEMA_VERSION,
    SITE_PATTERN,
    Artefact,
    ArtefactError,
    GeneratedPolicy,
    SpecInputError,
    load_artefact,
    site_family_id,
    split_family_id,
    validate_site_name,
    write_artefact,
)
from policy_artefact.numpy_runtime import MainPolicy, NumpyHyperNetwork, normalise_spec

__all__ = [
    "SCHEMA_VERSION",
    "SITE_PATTERN",
    "Artefact",
    "ArtefactError",
    "GeneratedPolicy",
    "MainPolicy",
    "MainPolicySpec",
    "NumpyHyperNetwork",
    "SpecInputError",
    "load_artefact",
    "normalise_spec",
    "site_family_id",
    "split_family_id",
    "validate_site_name",
    "write_artefact",
]
