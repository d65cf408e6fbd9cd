"""Progress of a long stage: a redrawn tqdm bar on a terminal, one line per stage otherwise.

A redrawn bar in a piped log (CI, `docker compose logs`, `... 2>&1 | tee`) becomes thousands of carriage-
return frames, so when the stream is not a terminal the stage prints one line when it ends (count and wall
time) instead. `DCOPILOT_PROGRESS=lines|bar|off` overrides the detection.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterable, Iterator
from types import TracebackType
from typing import IO, Any, Self, TypeVar

T = TypeVar("T")
MODES = ("bar", "lines", "off")


def progress_mode(stream: IO[str]) -> str:
    """`bar` on a terminal, else `lines`; the environment variable DCOPILOT_PROGRESS wins when valid."""
    forced = os.environ.get("DCOPILOT_PROGRESS", "").strip().lower()
    if forced in MODES:
        return forced
    isatty = getattr(stream, "isatty", None)
    return "bar" if isatty is not None and isatty() else "lines"


class Stage:
    """Counts the work of one stage; `update(n)`, `close()`, usable as a context manager."""

    def __init__(self, total: int, desc: str, unit: str = "it", stream: IO[str] | None = None) -> None:
        self.total, self.desc, self.unit, self.n = total, desc, unit, 0
        self.stream = stream if stream is not None else sys.stderr
        self.mode = progress_mode(self.stream)
        self.t0 = time.monotonic()
        self._bar: Any = None
        self._closed = False
        if self.mode == "bar" and total > 0:
            try:
                from tqdm import tqdm
            except ImportError:  # an image without tqdm (the emulator's): one line per stage
                self.mode = "lines"
            else:
                self._bar = tqdm(total=total, desc=desc, unit=unit, file=self.stream, leave=False)

    def update(self, n: int = 1) -> None:
        self.n += n
        if self._bar is not None:
            self._bar.update(n)

    def close(self) -> None:
        """End the stage: close the bar, or print its one line (`desc: n/total unit in s`)."""
        if self._closed:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.close()
        elif self.mode == "lines" and self.total > 0:
            wall = time.monotonic() - self.t0
            print(
                f"{self.desc}: {self.n}/{self.total} {self.unit} in {wall:.1f} s",
                file=self.stream,
                flush=True,
            )

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def track(items: Iterable[T], desc: str, total: int | None = None, unit: str = "it") -> Iterator[T]:
    """Iterate `items` inside a `Stage` (total from `len(items)` when not given)."""
    n = total if total is not None else len(items)  # type: ignore[arg-type]
    with Stage(n, desc, unit) as stage:
        for item in items:
            yield item
            stage.update()
