"""Plain-text tables and value formatting for the CLI."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

SIGNIFICANT = 4  # digits a number keeps (all of its integer digits, whatever this says)
MAX_DECIMALS = 4  # and never more decimals than this: 7.08e-13 is "0", not an exponent


def number(v: float, significant: int = SIGNIFICANT, max_decimals: int = MAX_DECIMALS) -> str:
    """A float as a person reads it: `significant` digits, at most `max_decimals` decimals, no exponent,
    no trailing zeros (145.00000000071 -> '145', 721.1719999986599 -> '721.2', 1e-11 -> '0')."""
    if not math.isfinite(v):
        return str(v)
    if v == 0:
        return "0"
    decimals = min(max_decimals, max(0, significant - 1 - math.floor(math.log10(abs(v)))))
    text = f"{v:.{decimals}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def plus_minus(v: float | None, err: float | None, unit: str = "") -> str:
    """'estimate ± error unit', both with :func:`number` (the error with 2 significant digits)."""
    if v is None:
        return "-"
    text = number(v) + (f" ± {number(err, 2)}" if err is not None else "")
    return f"{text} {unit}" if unit else text


def duration(seconds: float | None) -> str:
    """An age as a person reads it: '40 s', '12 min', '5.2 h', '152 d'."""
    if seconds is None:
        return "-"
    for limit, unit, scale in ((120, "s", 1), (7200, "min", 60), (172800, "h", 3600)):
        if seconds < limit:
            return f"{number(seconds / scale, 2)} {unit}"
    return f"{number(seconds / 86400, 3)} d"


def fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return number(v)
    return str(v)


def when(iso: str | None) -> str:
    """ISO 8601 UTC -> 'YYYY-MM-DD HH:MM:SS' (UTC)."""
    if not iso:
        return "-"
    return iso.replace("T", " ").split(".")[0].removesuffix("Z").removesuffix("+00:00")


def pairs(d: dict[str, Any] | None) -> str:
    return ", ".join(f"{k}={fmt(v)}" for k, v in (d or {}).items()) or "-"


def table(headers: Sequence[str], rows: Sequence[Sequence[Any]], max_width: int = 60) -> str:
    """Columns padded to the widest cell (cells longer than max_width are cut with '…')."""
    cells = [[_cut(fmt(c) if not isinstance(c, str) else c, max_width) for c in r] for r in rows]
    widths = [max([len(h), *(len(r[i]) for r in cells)]) for i, h in enumerate(headers)]
    line = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()  # noqa: E731
    return "\n".join([line(list(headers)), line(["-" * w for w in widths]), *(line(r) for r in cells)])


def block(items: Sequence[tuple[str, Any]]) -> str:
    """'key: value' lines, keys aligned."""
    w = max(len(k) for k, _ in items)
    return "\n".join(f"{k.ljust(w)}  {v if isinstance(v, str) else fmt(v)}" for k, v in items)


def _cut(s: str, n: int) -> str:
    return s if len(s) <= n else s[: n - 1] + "…"
