"""Artefact discovery on the file system: ``<models_dir>/<family>/manifest.json``."""

from __future__ import annotations

import logging
from pathlib import Path

from policy_artefact import Artefact, ArtefactError, load_artefact

log = logging.getLogger("dcopilot.families")


def discover(models_dir: Path) -> tuple[dict[str, Artefact], dict[str, str]]:
    """Load every artefact folder; return ``(family -> artefact, folder -> error message)``."""
    loaded: dict[str, Artefact] = {}
    errors: dict[str, str] = {}
    if not models_dir.is_dir():
        log.warning("models dir %s does not exist: no families are served", models_dir)
        return loaded, errors
    for folder in sorted(p for p in models_dir.iterdir() if p.is_dir() and not p.name.startswith(".")):
        if not (folder / "manifest.json").exists():
            continue
        try:
            art = load_artefact(folder)
        except ArtefactError as exc:
            log.error("artefact %s refused: %s", folder, exc)
            errors[folder.name] = str(exc)
            continue
        if art.family in loaded:
            errors[folder.name] = (
                f"duplicate family {art.family!r} (already loaded from {loaded[art.family].path})"
            )
            continue
        if art.family != folder.name:
            log.warning("artefact folder %s holds family %r", folder, art.family)
        loaded[art.family] = art
        log.info(
            "loaded artefact %s version %s (%s)", art.family, art.artefact_version, art.version_hash[:12]
        )
    return loaded, errors
