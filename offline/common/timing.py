"""Stage timer and the makespan table (paper appendix, Table "Offline compute makespan")."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

# Paper stage names first (appendix table order), then this pipeline's extra stages.
PAPER_STAGES = (
    "initialize rewards",
    "verify rewards",
    "evaluation",
    "sample new rewards",
    "policy training",
    "policy rollout",
    "hypernetwork training",
)


class Timer:
    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.t0 = time.perf_counter()

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        t = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t

    @property
    def total(self) -> float:
        return time.perf_counter() - self.t0

    def as_dict(self) -> dict[str, float]:
        d = {k: round(v, 2) for k, v in self.ordered()}
        d["total makespan"] = round(self.total, 2)
        return d

    def ordered(self) -> list[tuple[str, float]]:
        keys = [k for k in PAPER_STAGES if k in self.seconds]
        keys += [k for k in self.seconds if k not in PAPER_STAGES]
        return [(k, self.seconds[k]) for k in keys]

    def table(self, title: str = "makespan") -> str:
        rows = self.ordered()
        w = max([len(k) for k, _ in rows] + [len("total makespan")])
        lines = [f"{title}", f"{'stage'.ljust(w)}  time (s)", f"{'-' * w}  --------"]
        lines += [f"{k.ljust(w)}  {v:8.1f}" for k, v in rows]
        lines.append(f"{'-' * w}  --------")
        lines.append(f"{'total makespan'.ljust(w)}  {self.total:8.1f}")
        return "\n".join(lines)
