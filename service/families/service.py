"""The artefact registry held by the app, and the family views."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from policy_artefact import Artefact
from service.errors import NotFoundError, UnavailableError
from service.families.repository import discover


class ArtefactRegistry:
    def __init__(self, artefacts: dict[str, Artefact], errors: dict[str, str] | None = None) -> None:
        self.artefacts = artefacts
        self.errors = errors or {}

    @classmethod
    def from_dir(cls, models_dir: Path) -> ArtefactRegistry:
        return cls(*discover(models_dir))

    def get(self, family: str) -> Artefact:
        art = self.artefacts.get(family)
        if art is None:
            raise NotFoundError(
                f"family {family!r} has no loaded artefact; loaded families: {sorted(self.artefacts)}",
                "family",
            )
        return art

    def for_zone(self, family: str) -> Artefact:
        art = self.artefacts.get(family)
        if art is None:
            raise UnavailableError(
                f"the artefact of family {family!r} is not loaded in this service", "family"
            )
        return art


def family_view(art: Artefact) -> dict[str, Any]:
    m = art.manifest
    return {
        "family": art.family,
        "title": m.get("title", ""),
        "artefact_version": art.artefact_version,
        "artefact_hash": art.version_hash,
        "created_at": m["created_at"],
        "observations": [_var(v) for v in m["observations"]],
        "actions": [{**_var(v), "conservative": float(v["conservative"])} for v in m["actions"]],
        "mu": [_var(v) for v in m["mu"]],
        "psi": [_var(v) for v in m["psi"]],
        "sla": dict(m["sla"]),
        "main_policy": {**m["main_policy"], "n_params": art.spec.n_params},
        "mu_estimator": m.get("mu_estimator"),
        "evaluation": m.get("evaluation", {}),
    }


def _var(v: dict[str, Any]) -> dict[str, Any]:
    return {"name": v["name"], "unit": v["unit"], "low": float(v["low"]), "high": float(v["high"])}
