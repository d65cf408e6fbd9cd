"""The contract's two errors: a bad artefact and a bad mu/psi input, each naming its culprit."""

from __future__ import annotations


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
