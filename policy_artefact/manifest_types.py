"""The building blocks of the manifest models: strict scalar types whose refusals say what was expected,
the frozen :class:`Section` base, and :class:`FieldError`, the refusal a model raises for a field."""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field


class FieldError(ValueError):
    """A refusal raised inside a model: ``field`` is relative to the object validated (``""``: the object
    itself), ``template`` the message with ``{field}`` where the full field path goes."""

    def __init__(self, field: str, template: str, file: str | None = None) -> None:
        super().__init__(template.replace("{field}", field or "value"))
        self.field, self.template, self.file = field, template, file


def _finite(x: Any) -> Any:
    if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
        raise FieldError("", f"{{field}} must be a finite number, got {x!r}")
    return x


def positive(x: Any) -> Any:
    if _finite(x) <= 0:
        raise FieldError("", f"{{field}} must be positive, got {x!r}")
    return x


def _positive_int(x: Any) -> Any:
    if isinstance(x, bool) or not isinstance(x, int) or x <= 0:
        raise FieldError("", f"{{field}} must be a positive integer, got {x!r}")
    return x


def _name(x: Any) -> Any:
    if not isinstance(x, str) or not x:
        raise FieldError("", f"{{field}} must be a non-empty string, got {x!r}")
    return x


Finite = Annotated[float, BeforeValidator(_finite)]
Positive = Annotated[float, Field(gt=0), BeforeValidator(positive)]
PositiveInt = Annotated[int, Field(gt=0), BeforeValidator(_positive_int)]
Name = Annotated[str, Field(min_length=1), BeforeValidator(_name)]
Layers = Annotated[list[PositiveInt], Field(min_length=1, description="hidden layer widths")]


class Section(BaseModel):
    """A manifest object: frozen, strict types, extra keys kept."""

    model_config = ConfigDict(frozen=True, strict=True, extra="allow")

    def as_json(self) -> dict[str, Any]:
        """The object as the manifest's JSON holds it (the keys it was given, extras included)."""
        return self.model_dump(exclude_unset=True)
