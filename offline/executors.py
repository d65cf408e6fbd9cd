"""Executors for stages that fan out over specs: a local process pool (default) and Ray.

Both run a module-level function over a list of picklable items and return the results in input order,
with a progress bar (one line per stage when the output is not a terminal: `plant.progress`). Workers run single-threaded torch/BLAS (one core per task), which is what makes
``n_workers`` = cores the fastest setting for many small SB3 trainings.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, TypeVar

from plant.progress import Stage, track

T = TypeVar("T")
R = TypeVar("R")

_THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")


def cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


def _worker_init() -> None:
    for v in _THREAD_VARS:
        os.environ[v] = "1"
    try:
        import torch

        torch.set_num_threads(1)
    except Exception:  # pragma: no cover - torch always present in this project
        pass


def _call(fn: Callable[[Any], Any], item: Any) -> Any:
    _worker_init()
    return fn(item)


class Executor:
    kind = "base"
    n_workers = 1

    def map(self, fn: Callable[[T], R], items: Sequence[T], desc: str = "") -> list[R]:
        """``[fn(item) for item in items]``, in input order, fanned out over the workers."""
        raise NotImplementedError

    def close(self) -> None:  # pragma: no cover - trivial
        pass

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "workers": self.n_workers}


class SerialExecutor(Executor):
    """In-process, one item at a time (debugging; also used for a single item)."""

    kind = "serial"

    def map(self, fn: Callable[[T], R], items: Sequence[T], desc: str = "") -> list[R]:
        items = list(items)
        return [fn(it) for it in track(items, desc or "items")]


class LocalExecutor(Executor):
    """A process pool (spawned workers, kept for the whole build) using all cores by default."""

    kind = "local"

    def __init__(self, workers: int | None = None) -> None:
        self.n_workers = max(1, int(workers or cpu_count()))
        self._pool: ProcessPoolExecutor | None = None

    def _get(self) -> ProcessPoolExecutor:
        if self._pool is None:
            import multiprocessing as mp

            self._pool = ProcessPoolExecutor(
                max_workers=self.n_workers, mp_context=mp.get_context("spawn"), initializer=_worker_init
            )
        return self._pool

    def map(self, fn: Callable[[T], R], items: Sequence[T], desc: str = "") -> list[R]:
        items = list(items)
        if not items:
            return []
        if self.n_workers == 1:
            return SerialExecutor().map(fn, items, desc)
        pool = self._get()
        futures = {pool.submit(_call, fn, it): i for i, it in enumerate(items)}
        results: list[Any] = [None] * len(items)  # filled in completion order
        pending = set(futures)
        with Stage(len(items), desc or "items") as bar:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    results[futures[f]] = f.result()  # re-raises a worker's exception here
                    bar.update(1)
        return results

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class RayExecutor(Executor):
    """Ray tasks (``--executor ray``): a local Ray instance by default or ``address`` of a cluster.
    Needs the optional extra ``dcopilot[distributed]``."""

    kind = "ray"

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        try:
            import ray
        except ImportError as exc:  # pragma: no cover - depends on the extra
            raise RuntimeError(
                "the ray executor needs the optional extra: pip install 'dcopilot[distributed]'"
            ) from exc
        self._ray = ray
        self._started = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address:
                kwargs["address"] = address
            else:
                kwargs["num_cpus"] = int(workers or cpu_count())
            env = {v: "1" for v in _THREAD_VARS}
            kwargs["runtime_env"] = {"env_vars": env}
            ray.init(**kwargs)
            self._started = True
        self.n_workers = int(ray.cluster_resources().get("CPU", 1))
        self._remote = ray.remote(num_cpus=1)(_call)

    def map(self, fn: Callable[[T], R], items: Sequence[T], desc: str = "") -> list[R]:
        items = list(items)
        if not items:
            return []
        ray = self._ray
        refs = [self._remote.remote(fn, it) for it in items]
        index = {r: i for i, r in enumerate(refs)}
        results: list[Any] = [None] * len(items)  # filled in completion order
        pending = list(refs)
        with Stage(len(items), desc or "items") as bar:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for r in done:
                    results[index[r]] = ray.get(r)
                    bar.update(1)
        return results

    def close(self) -> None:
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()
            self._started = False


def make_executor(kind: str = "local", workers: int | None = None, address: str | None = None) -> Executor:
    if kind == "local":
        return LocalExecutor(workers)
    if kind == "serial":
        return SerialExecutor()
    if kind == "ray":
        return RayExecutor(address=address, workers=workers)
    raise ValueError(f"unknown executor {kind!r}; use local, serial or ray")
