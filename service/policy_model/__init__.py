"""Hypernetwork policy model and artefact format (owned by the service, consumed by ``offline``).

Import the torch parts from :mod:`service.policy_model.hypernet` explicitly; this package's top level
only pulls in numpy so the serving hot path never needs torch.
"""

from service.policy_model.architecture import MainPolicySpec
from service.policy_model.artefact import (
    SCHEMA_VERSION,
    Artefact,
    ArtefactError,
    GeneratedPolicy,
    SpecInputError,
    load_artefact,
    make_test_artefact,
    write_artefact,
)
from service.policy_model.numpy_runtime import MainPolicy, NumpyHyperNetwork, normalise_spec

__all__ = [
    "SCHEMA_VERSION",
    "Artefact",
    "ArtefactError",
    "GeneratedPolicy",
    "MainPolicy",
    "MainPolicySpec",
    "NumpyHyperNetwork",
    "SpecInputError",
    "load_artefact",
    "make_test_artefact",
    "normalise_spec",
    "write_artefact",
]
