"""Shared pydantic types of the REST contract."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

# A JSON number that is finite (NaN/Infinity refused) and really a number (no strings, no booleans).
FiniteFloat = Annotated[float, Field(allow_inf_nan=False, strict=True)]
NonNegativeFloat = Annotated[float, Field(allow_inf_nan=False, strict=True, ge=0)]
VarName = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z][A-Za-z0-9_]*$")]
ZoneId = Annotated[
    str,
    Field(
        min_length=1,
        max_length=64,
        pattern=r"^[a-z0-9][a-z0-9_-]*$",
        description="lower-case letters, digits, '-' and '_'",
        examples=["zone1"],
    ),
]
Units = Annotated[
    dict[VarName, Annotated[str, Field(max_length=16)]] | None,
    Field(description="optional name -> unit; a unit that differs from the family's is refused"),
]


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ErrorDetail(BaseModel):
    code: str
    message: str
    field: str | None = None


class ErrorResponse(BaseModel):
    error: ErrorDetail


ERROR_RESPONSES = {
    401: {"model": ErrorResponse, "description": "missing or unknown API key"},
    403: {"model": ErrorResponse, "description": "the key's role may not do this"},
    404: {"model": ErrorResponse, "description": "unknown zone, family or revision"},
    422: {"model": ErrorResponse, "description": "invalid input (names, units, numbers, envelope)"},
}
