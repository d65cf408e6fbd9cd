"""The one timestamp type of the REST contract, and tolerant conversion of stored times.

Every timestamp the service takes (an action's observation time, a telemetry sample's time, ...) is
:data:`Timestamp`: epoch seconds (UTC) as a JSON number, or an ISO 8601 / RFC 3339 string with a UTC
offset (``2026-12-16T02:00:00Z``, ``2026-12-16T03:00:00+01:00``). Both become float epoch seconds.
The valid range is :data:`EARLIEST` .. :data:`LATEST` (2000-01-01 .. 2100-01-01 UTC): a number in the
matching millisecond (or microsecond) range is refused with a hint, since it is the commonest unit slip.

Reads never trust stored values: :func:`to_datetime` turns whatever an older version stored into a
datetime or ``None``, so one bad row cannot break a listing.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime
from typing import Annotated, Any

from pydantic import PlainValidator, WithJsonSchema
from pydantic_core import PydanticCustomError

EARLIEST = 946_684_800.0  # 2000-01-01T00:00:00Z
LATEST = 4_102_444_800.0  # 2100-01-01T00:00:00Z
RANGE_TEXT = "2000-01-01 .. 2100-01-01 UTC (epoch seconds 946684800 .. 4102444800)"


def _refuse(message: str) -> PydanticCustomError:
    return PydanticCustomError("timestamp", message)


def parse_timestamp(value: Any) -> float:
    """Epoch seconds from a number or an ISO 8601 string, inside the documented range."""
    if isinstance(value, bool):
        raise _refuse("must be epoch seconds (a number) or an ISO 8601 string, not a boolean")
    if isinstance(value, int | float):
        t = float(value)
        if not math.isfinite(t):
            raise _refuse("must be a finite number of epoch seconds")
        if EARLIEST * 1e3 <= t <= LATEST * 1e3:
            raise _refuse(
                f"{value:g} looks like milliseconds; send epoch seconds ({t / 1e3:.3f}) in {RANGE_TEXT}"
            )
        if EARLIEST * 1e6 <= t <= LATEST * 1e6:
            raise _refuse(
                f"{value:g} looks like microseconds; send epoch seconds ({t / 1e6:.3f}) in {RANGE_TEXT}"
            )
    elif isinstance(value, str):
        try:
            dt = datetime.fromisoformat(value.strip())
        except ValueError:
            raise _refuse(
                f"{value[:40]!r} is not an ISO 8601 time; send e.g. '2026-12-16T02:00:00Z' or epoch seconds"
            ) from None
        if dt.tzinfo is None:
            raise _refuse(f"{value[:40]!r} has no UTC offset; add 'Z' (UTC) or '+hh:mm'")
        t = dt.timestamp()
    else:
        raise _refuse("must be epoch seconds (a number) or an ISO 8601 string")
    if not EARLIEST <= t <= LATEST:
        raise _refuse(f"{value!r} is outside {RANGE_TEXT}")
    return t


Timestamp = Annotated[
    float,
    PlainValidator(parse_timestamp),
    WithJsonSchema(
        {
            "anyOf": [
                {"type": "number", "minimum": EARLIEST, "maximum": LATEST},
                {"type": "string", "format": "date-time"},
            ],
            "description": f"epoch seconds (UTC) or ISO 8601 with a UTC offset; {RANGE_TEXT}",
            "examples": [1.7e9, "2026-12-16T02:00:00Z"],
        }
    ),
]


def parse_query_timestamp(value: Any) -> float:
    """:func:`parse_timestamp` for a query parameter, where every value arrives as text: a numeric text is
    epoch seconds, anything else must be ISO 8601."""
    if isinstance(value, str):
        try:
            number = float(value)
        except ValueError:
            return parse_timestamp(value)
        return parse_timestamp(number)
    return parse_timestamp(value)


QueryTimestamp = Annotated[
    float,
    PlainValidator(parse_query_timestamp),
    WithJsonSchema(
        {
            "type": "string",
            "description": f"epoch seconds or ISO 8601 with a UTC offset; {RANGE_TEXT}",
            "examples": ["1700000000", "2026-12-16T02:00:00Z"],
        }
    ),
]


def valid_time(t: float | None) -> float | None:
    """``t`` when it is a usable epoch time in the documented range, else ``None`` (stored garbage)."""
    if t is None or not isinstance(t, int | float) or not EARLIEST <= t <= LATEST:
        return None
    return float(t)


def to_datetime(t: float | None) -> datetime | None:
    """A stored epoch time as an aware UTC datetime; ``None`` when absent or unusable."""
    t = valid_time(t)
    return datetime.fromtimestamp(t, UTC) if t is not None else None
