"""Plain-text tables and value formatting for the CLI."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.0f}"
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
