"""Time of the safety layer and of the whole in-process control step on the action-replay scenario.

Serves the 200 recorded steps of tests/service/action_replay.py once through ``ActionService.act``, keeps
the ``SafetyLayer.step`` calls it made (the policy's output frozen), then replays them on fresh layers;
prints the thread time per step, min and median over ``--runs`` runs (thread time: the other processes on a
shared machine count less than in wall time). Compare two checkouts by running it with each on PYTHONPATH,
alternating a few times:

    PYTHONPATH=$PWD python scripts/bench_safety_layer.py [--runs 30]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "service"))


def per_step_us(run: Any, n: int, runs: int) -> tuple[float, float]:
    times = []
    for _ in range(runs):
        t0 = time.thread_time()
        run()
        times.append((time.thread_time() - t0) / n * 1e6)
    return min(times), statistics.median(times)


def main() -> None:
    from action_replay import action_service, scenario

    from service.actions.safety import SafetyLayer
    from service.actions.schemas import ActionRequest

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=30)
    args = p.parse_args()
    with action_service() as svc:
        reqs = [(z, ActionRequest.model_validate(b)) for z, b in scenario()]
        calls: list[tuple[Any, ...]] = []
        step = SafetyLayer.step

        def recording(self: SafetyLayer, *a: Any) -> Any:
            frozen = a[7]()  # the policy's output of this step, served again on replay
            calls.append((*a[:7], frozen.copy, *a[8:]))
            return step(self, *a)

        SafetyLayer.step = recording  # type: ignore[method-assign]
        for z, r in reqs:
            svc.act(z, r)
        SafetyLayer.step = step  # type: ignore[method-assign]

        def layer_run() -> None:
            layer = SafetyLayer(svc._s)
            for a in calls:
                layer.step(*a)

        def act_run() -> None:
            svc.safety = SafetyLayer(svc._s)
            for z, r in reqs:
                svc.act(z, r)

        lo, med = per_step_us(layer_run, len(calls), args.runs)
        print(
            f"SafetyLayer.step: min {lo:.1f} us, median {med:.1f} us per step ({len(calls)} steps x {args.runs})"
        )
        lo, med = per_step_us(act_run, len(reqs), max(3, args.runs // 2))
        print(f"ActionService.act: min {lo:.1f} us, median {med:.1f} us per step (policy forward included)")


if __name__ == "__main__":
    main()
