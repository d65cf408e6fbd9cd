"""What every table and figure of an evaluation folder was made with: each family's artefact version (and
manifest hash) and the command, so a figure copied into a paper or a slide still says where it came from.

The versions are read from the raw records themselves (``raw/<f>/status.json``'s ``artefact``, written by
the runner; older folders: the ``dcopilot`` record's info), never from ``models/`` at table time: a table
rebuilt after an artefact changed must still name the artefact its numbers came from.
``<out>/provenance.json`` keeps the same facts for tests and tools (``committed``: is ``models/<f>``'s manifest
that version, byte for byte, now).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

HASH_SHOWN = 12  # hex digits of the manifest hash printed beside a version


@dataclass(frozen=True)
class ArtefactUsed:
    """One family's artefact as an evaluation ran it."""

    family: str
    version: str
    version_hash: str

    @property
    def short(self) -> str:
        return f"{self.version} ({self.version_hash[:HASH_SHOWN]})"


@dataclass(frozen=True)
class Provenance:
    """The artefacts of the families in a results folder and the command that made it."""

    artefacts: dict[str, ArtefactUsed]
    command: str

    def for_families(self, families: list[str] | tuple[str, ...] | None = None) -> str:
        """One line naming the artefacts of ``families`` (all when None) and the command."""
        fams = sorted(self.artefacts) if families is None else families
        used = [self.artefacts[f].short for f in fams if f in self.artefacts]
        missing = [f for f in fams if f not in self.artefacts]
        parts = [
            "artefacts " + ", ".join(used) if used else "",
            "no artefact recorded for " + ",".join(missing) if missing else "",
            f"made by `{self.command}`" if self.command else "",
        ]
        return "; ".join(p for p in parts if p)

    def figure_text(self, families: list[str] | tuple[str, ...] | None = None) -> str:
        """The stamp printed in a figure's corner (plain text: no markdown backticks)."""
        return self.for_families(families).replace("`", "")


def artefact_of_record(raw_family: Path) -> ArtefactUsed | None:
    """The artefact a family's raw records were made with (None when no record names one)."""
    fam = raw_family.name
    status = _load(raw_family / "status.json") or {}
    art = status.get("artefact")
    if isinstance(art, dict) and art.get("version"):
        return ArtefactUsed(fam, str(art["version"]), str(art.get("version_hash", "")))
    info = (_load(raw_family / "dcopilot.json") or {}).get("info", {})
    if info.get("version"):
        return ArtefactUsed(fam, str(info["version"]), str(info.get("version_hash", "")))
    return None


def read(out: Path, command: str = "") -> Provenance:
    """The provenance of ``out``: artefacts from its raw records, the command from ``run.json`` (or
    ``command`` when given: the run being written)."""
    arts = {}
    for d in sorted(p for p in (out / "raw").glob("*") if p.is_dir()):
        a = artefact_of_record(d)
        if a is not None:
            arts[d.name] = a
    if not command:
        command = str((_load(out / "run.json") or {}).get("command", ""))
    return Provenance(arts, command)


def write(out: Path, prov: Provenance, models: Path | None) -> None:
    """``<out>/provenance.json``; ``committed`` says whether ``models/<f>`` holds the version now."""
    doc: dict[str, Any] = {"command": prov.command, "artefacts": {}}
    for fam, a in prov.artefacts.items():
        manifest = models / fam / "manifest.json" if models is not None else None
        now = hashlib.sha256(manifest.read_bytes()).hexdigest() if manifest and manifest.exists() else None
        doc["artefacts"][fam] = {**asdict(a), "committed": None if now is None else now == a.version_hash}
    (out / "provenance.json").write_text(json.dumps(doc, indent=1) + "\n")


def _load(path: Path) -> Any:
    return json.loads(path.read_text()) if path.exists() else None
