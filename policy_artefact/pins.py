"""Pinned artefacts: the list of trusted manifest hashes a deployment serves.

A manifest pins the sha256 of every file of its artefact, so the sha256 of ``manifest.json`` authenticates
the whole folder. The pin file (``artefact-pins.json`` beside the artefact folders by default) maps each
folder (= family) to that hash::

    {"format": "dcopilot-artefact-pins-v1", "artefacts": {"a": "<sha256 of a/manifest.json>", ...}}

The service serves only pinned artefacts: an edited manifest, or weights and manifest changed together,
no longer match the pin. :func:`policy_artefact.write_artefact` pins what it writes (so a rebuilt artefact
changes the committed pin file, visibly, in the same commit); ``python -m service pin-artefacts`` pins an
existing folder after review. A deployment that keeps its models on a writable volume points
``DCOPILOT_ARTEFACT_PINS`` to a pin file outside it (read-only).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
from collections.abc import Iterator
from pathlib import Path

PINS_FILE = "artefact-pins.json"
PINS_FORMAT = "dcopilot-artefact-pins-v1"


class PinsError(ValueError):
    """The pin file is unreadable or malformed."""


def manifest_sha256(folder: Path) -> str:
    return hashlib.sha256((folder / "manifest.json").read_bytes()).hexdigest()


def read_pins(path: Path) -> dict[str, str]:
    """``folder -> manifest sha256``; :class:`FileNotFoundError` when absent, :class:`PinsError` when bad."""
    try:
        doc = json.loads(path.read_bytes())
    except FileNotFoundError:
        raise
    except (OSError, ValueError) as exc:
        raise PinsError(f"{path}: not a readable JSON pin file: {exc}") from None
    arts = doc.get("artefacts") if isinstance(doc, dict) else None
    if not isinstance(doc, dict) or doc.get("format") != PINS_FORMAT or not isinstance(arts, dict):
        raise PinsError(f"{path}: expected {{'format': {PINS_FORMAT!r}, 'artefacts': {{folder: sha256}}}}")
    for k, v in arts.items():
        if not isinstance(v, str) or len(v) != 64 or any(c not in "0123456789abcdef" for c in v.lower()):
            raise PinsError(f"{path}: artefacts[{k!r}] must be a sha256 hex digest")
    return {str(k): v.lower() for k, v in arts.items()}


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """Serialise writers on the pin file's directory (no lock file left behind)."""
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def pin(path: Path, updates: dict[str, str]) -> dict[str, str]:
    """Set ``folder -> manifest sha256`` entries in the pin file at ``path`` (created if absent); atomic
    and serialised against concurrent writers. Returns the whole pin set."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with _locked(path):
        try:
            pins = read_pins(path)
        except FileNotFoundError:
            pins = {}
        pins.update(updates)
        doc = {"format": PINS_FORMAT, "artefacts": dict(sorted(pins.items()))}
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
        os.replace(tmp, path)
    return pins
