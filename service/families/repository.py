"""Artefact discovery on the file system: ``<models_dir>/<family>/manifest.json``, authenticated by pins.

Every non-hidden folder of the models directory must be an artefact whose folder name is its family
and whose ``manifest.json`` hash is pinned (:mod:`policy_artefact.pins`; ``DCOPILOT_ARTEFACT_VERIFY=off``
skips the pin check in development). A folder that fails any check is refused alone, with a log line and
the reason: the other families keep serving.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

from policy_artefact import Artefact, ArtefactError, load_artefact
from policy_artefact.pins import PinsError, read_pins

log = logging.getLogger("dcopilot.families")
REFUSAL_REASONS = ("no_manifest", "malformed", "misnamed", "unpinned", "tampered")


@dataclass
class Discovery:
    artefacts: dict[str, Artefact] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)  # folder -> message
    reasons: dict[str, str] = field(default_factory=dict)  # folder -> one of REFUSAL_REASONS

    def refuse(self, folder: Path, reason: str, message: str) -> None:
        log.error("artefact folder %s refused (%s): %s", folder, reason, message)
        self.errors[folder.name], self.reasons[folder.name] = message, reason


def discover(models_dir: Path, pins_path: Path | None = None, verify: bool = True) -> Discovery:
    """Load every artefact folder of ``models_dir``; pins from ``pins_path`` (default: the pin file in
    ``models_dir``)."""
    out = Discovery()
    if not models_dir.is_dir():
        log.warning("models dir %s does not exist: no families are served", models_dir)
        return out
    pins_path = pins_path or models_dir / "artefact-pins.json"
    pins: dict[str, str] | None = None
    pins_problem = ""
    if verify:
        try:
            pins = read_pins(pins_path)
        except FileNotFoundError:
            pins_problem = f"no pin file {pins_path}"
        except PinsError as exc:
            pins_problem = str(exc)
    for folder in sorted(p for p in models_dir.iterdir() if p.is_dir() and not p.name.startswith(".")):
        if not (folder / "manifest.json").is_file():
            found = sorted(p.name for p in folder.iterdir())[:8]
            out.refuse(folder, "no_manifest", f"{folder} has no manifest.json (it holds {found})")
            continue
        try:
            art = load_artefact(folder)
        except ArtefactError as exc:
            out.refuse(folder, "malformed", str(exc))
            continue
        except Exception as exc:  # a manifest field of the wrong type must not stop the other families
            out.refuse(folder, "malformed", f"{folder}: manifest is malformed ({type(exc).__name__}: {exc})")
            continue
        if art.family != folder.name:
            out.refuse(
                folder,
                "misnamed",
                f"{folder} holds family {art.family!r}: an artefact folder must be named after its family",
            )
            continue
        if verify:
            pinned = pins.get(folder.name) if pins is not None else None
            if pinned is None:
                why = pins_problem or f"{folder.name!r} is not pinned in {pins_path}"
                out.refuse(
                    folder,
                    "unpinned",
                    f"{why}; after reviewing the artefact run 'python -m service pin-artefacts "
                    f"{folder.name}'",
                )
                continue
            if pinned != art.version_hash:
                out.refuse(
                    folder,
                    "tampered",
                    f"{folder}/manifest.json has sha256 {art.version_hash[:16]}…, the pin in {pins_path} "
                    f"says {pinned[:16]}…: the artefact changed since it was pinned",
                )
                continue
        out.artefacts[art.family] = art
        log.info(
            "loaded artefact %s version %s (%s)", art.family, art.artefact_version, art.version_hash[:12]
        )
    return out
