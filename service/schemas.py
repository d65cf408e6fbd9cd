"""Shared pydantic types of the REST contract."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field

# A JSON number that is finite (NaN/Infinity refused) and really a number (no strings, no booleans).
FiniteFloat = Annotated[float, Field(allow_inf_nan=False, strict=True)]
NonNegativeFloat = Annotated[float, Field(allow_inf_nan=False, strict=True, ge=0)]
# Row ids and revision numbers: 64-bit on every backend, so a larger number is a client error, not a 500.
MAX_DB_INT = 2**63 - 1
VarName = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z][A-Za-z0-9_]*$")]


ZONE_ID_INPUT_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]*$"


def _fold_zone_id(v: object) -> object:
    """Zone ids are case-insensitive: a BMS's `DC1-ZONE1` is the zone `dc1-zone1`."""
    return v.lower() if isinstance(v, str) else v


ZoneId = Annotated[
    str,
    BeforeValidator(_fold_zone_id),
    Field(
        min_length=1,
        max_length=64,
        pattern=r"^[a-z0-9][a-z0-9_.-]*$",
        description="letters, digits, '-', '_' and '.', starting with a letter or digit; case-insensitive "
        "(upper-case BMS names are accepted and stored lower-case)",
        examples=["dc1-zone1"],
        # the pattern a client's id must match (before folding): pydantic leaves the validated pattern out
        # of the JSON schema behind the folding validator, so the contract states it here
        json_schema_extra={"pattern": ZONE_ID_INPUT_PATTERN},
    ),
]
FamilyId = Annotated[
    str,
    Field(
        min_length=1,
        max_length=64,
        description="a loaded family id (GET /v1/families): a task family such as 'a', or a site artefact's "
        "'<base>@<site>'; exact (case-sensitive)",
        examples=["a"],
    ),
]
# how a zone is wired to its BMS: which setpoints the service writes (service.actions.integration)
Integration = Literal["direct", "supervisory"]
Units = Annotated[
    dict[VarName, Annotated[str, Field(max_length=32)]] | None,
    Field(
        description="optional name -> unit of the values sent; common spellings and the BACnet engineering "
        "unit names of the point list are accepted (C, °C, degC, degrees-celsius; F, °F, degF, "
        "degrees-fahrenheit: converted to C; kW, kilowatts, W, watts, MW: converted to kW; %RH, "
        "percent-relative-humidity, %; 1, fraction, no-units; L, liters); a unit that is neither the "
        "family's nor convertible to it is refused",
        examples=[{"zone_air_temperature": "degF", "it_power": "W"}],
    ),
]


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid")


class FieldError(BaseModel):
    """One bad field of a request."""

    code: str = Field(description="what is wrong (missing, out_of_range, non_finite, a pydantic type, ...)")
    message: str
    field: str | None = Field(None, description="dotted path of the field, e.g. observation.it_power")


class ErrorDetail(BaseModel):
    code: str
    message: str = Field(description="what is wrong; with several bad fields, every one of them")
    field: str | None = Field(None, description="the (first) field at fault")
    errors: list[FieldError] | None = Field(
        None,
        description="every bad field of the request, one entry each (422 invalid_request, and "
        "invalid_input for bad readings); absent on other errors",
    )


class ErrorResponse(BaseModel):
    error: ErrorDetail


ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    401: {"model": ErrorResponse, "description": "missing or unknown API key"},
    403: {"model": ErrorResponse, "description": "the key's role may not do this"},
    404: {"model": ErrorResponse, "description": "unknown zone, family or revision"},
    409: {"model": ErrorResponse, "description": "conflict with the current state (the message says which)"},
    413: {"model": ErrorResponse, "description": "body larger than DCOPILOT_MAX_BODY_BYTES (too_large)"},
    422: {
        "model": ErrorResponse,
        "description": "invalid request (schema, JSON: invalid_request) or input (names, units, numbers, "
        "envelope: invalid_input, outside_envelope)",
    },
    500: {"model": ErrorResponse, "description": "internal error; the request was not applied"},
    503: {"model": ErrorResponse, "description": "database or artefact unavailable; retry after Retry-After"},
}
