"""Parsing a manifest's JSON into a :class:`~policy_artefact.manifest.Manifest`, a refusal as an
:class:`~policy_artefact.errors.ArtefactError` that names the field (``field``: e.g.
``observations.it_power.high``, ``normalisation.obs_std[0]``, ``site.scene_sha256``) and says what was
expected."""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError
from pydantic_core import ErrorDetails

from policy_artefact.errors import ArtefactError
from policy_artefact.ids import MANIFEST
from policy_artefact.manifest import VARIABLE_SECTIONS, FieldError, Manifest

_MAX_LISTED = 5  # problems spelled out in one message

# what a pydantic error type says in words (the input follows where it helps)
_PHRASES = {
    "missing": "is missing",
    "model_type": "must be an object",
    "model_attributes_type": "must be an object",
    "dict_type": "must be an object",
    "list_type": "must be a list",
    "string_type": "must be a string",
    "int_type": "must be an integer",
    "float_type": "must be a finite number",
    "bool_type": "must be true or false",
    "too_short": "must not be empty",
}


def parse_manifest(raw: Any) -> Manifest:
    """``raw`` (the manifest's parsed JSON) as a :class:`Manifest`; :class:`ArtefactError` naming the first
    field at fault (and listing the others) unless it is a complete, consistent schema-1 manifest."""
    try:
        return Manifest.model_validate(raw)
    except ValidationError as exc:
        raise manifest_error(exc, raw) from None


def validate_manifest(raw: Any) -> None:
    """Raise :class:`ArtefactError` unless ``raw`` is a complete, consistent schema-1 manifest."""
    parse_manifest(raw)


def manifest_error(exc: ValidationError, raw: Any) -> ArtefactError:
    """One :class:`ArtefactError` for a refused manifest: the first problem's field and file."""
    problems = [_problem(e, raw) for e in exc.errors(include_url=False)]
    field, _, file = problems[0]
    said = [text for _, text, _ in problems[:_MAX_LISTED]]
    if len(problems) > _MAX_LISTED:
        said.append(f"and {len(problems) - _MAX_LISTED} more")
    message = "; ".join(said)
    if not message.startswith("manifest"):
        message = f"manifest: {message}"
    return ArtefactError(message, file or MANIFEST, field or None)


def _problem(e: ErrorDetails, raw: Any) -> tuple[str, str, str | None]:
    """(field, message, file) of one pydantic error."""
    where = _path(e["loc"], raw)
    err = (e.get("ctx") or {}).get("error")
    if isinstance(err, FieldError):
        field = _join(where, err.field)
        return field, err.template.replace("{field}", field), err.file
    phrase = _PHRASES.get(e["type"])
    if e["type"] == "literal_error":
        phrase = f"must be {(e.get('ctx') or {}).get('expected')}"
    if phrase is None:
        return where, f"{where or 'manifest'}: {e['msg']}", None
    got = "" if e["type"] == "missing" else f", got {e['input']!r}"
    return where, f"{where or 'manifest'} {phrase}{got}", None


def _join(where: str, field: str) -> str:
    if not field:
        return where
    if not where or field.startswith("["):
        return where + field
    return f"{where}.{field}"


def _path(loc: tuple[int | str, ...], raw: Any) -> str:
    """A pydantic location as the field path the messages use: an entry of a variable list by its name
    (``mu.server_units``) where it has one, other list items by index (``normalisation.obs_std[0]``)."""
    out, node = "", raw
    for i, part in enumerate(loc):
        if isinstance(part, int):
            item = node[part] if isinstance(node, list) and 0 <= part < len(node) else None
            name = item.get("name") if isinstance(item, dict) else None
            by_name = (
                out in VARIABLE_SECTIONS and isinstance(name, str) and name and loc[i + 1 :][:1] != ("name",)
            )
            out = f"{out}.{name}" if by_name else f"{out}[{part}]"
            node = item
        else:
            out = _join(out, part)
            node = node.get(part) if isinstance(node, dict) else None
    return out
