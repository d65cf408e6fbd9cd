"""In-process cost of one control step (:meth:`ActionService.act`, no HTTP), policy and fallback paths.

Serves 10,000 steps of zones inside their band (the policy acts: forward, clamp, rate limit, envelope)
and 10,000 of zones held hot (the fallback law acts), against the committed ``models/a`` artefact, and
prints the best 400-step chunk's mean per step in thread CPU time (the least disturbed by other jobs on a
shared machine) beside the mean over all. ``--profile`` adds the cProfile top functions of each path (over
2,000 further steps, so the policy path stays on the policy). ``--batch`` also serves 1000-step batches
through the batch route's handler (body parse, every step, the response's serialisation; no HTTP) and
prints the thread CPU per step and the parse and serialisation shares.

    PYTHONPATH=$PWD .venv/bin/python scripts/profile_actions.py [--profile] [--batch]
"""

from __future__ import annotations

import argparse
import cProfile
import math
import os
import pstats
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "service"))  # the replay harness: app, zones, observations

import action_replay  # noqa: E402

CHUNK = 400


def requests(zones: tuple[str, ...], temp: float) -> list[tuple[str, Any]]:
    from service.actions.schemas import ActionRequest

    return [
        (
            z,
            ActionRequest.model_validate(
                {
                    "timestamp": action_replay.T0 + action_replay.STEP * k,
                    "observation": action_replay._obs(k, temp + 0.3 * math.sin(k / 5), 17.5),
                }
            ),
        )
        for k in range(3000)
        for z in zones
    ]


def timed(actions: Any, reqs: list[tuple[str, Any]]) -> tuple[float, float]:
    best, total = math.inf, 0.0
    for c in range(0, len(reqs), CHUNK):
        chunk = reqs[c : c + CHUNK]
        t0 = time.thread_time()
        for zone, req in chunk:
            actions.act(zone, req)
        dt = time.thread_time() - t0
        best, total = min(best, dt / len(chunk)), total + dt
    return best * 1e6, total / len(reqs) * 1e6


def batch(actions: Any, zones: tuple[str, ...], calls: int = 5) -> None:
    """1000-step batches (the zones in turn, each step a new timestamp) through the batch handler."""
    import asyncio

    import orjson

    from service.actions import routes
    from service.actions.schemas import BatchRequest

    t0 = action_replay.T0 + 10_000 * action_replay.STEP  # after the in-process paths' steps
    bodies = []
    for c in range(calls):
        steps = [
            {"zone_id": zones[i % len(zones)], "timestamp": t0 + action_replay.STEP * (c * 1000 + i),
             "observation": action_replay._obs(i, 24.0 + 0.3 * math.sin(i / 5), 17.5)}
            for i in range(1000)
        ]  # fmt: skip
        bodies.append(orjson.dumps({"steps": steps}))
    best = parse = dump = math.inf
    for raw in bodies:
        t = time.thread_time()
        BatchRequest.model_validate_json(raw)
        parse = min(parse, time.thread_time() - t)
        t = time.thread_time()
        out = asyncio.run(routes._batch(actions, raw))
        best = min(best, time.thread_time() - t)
        t = time.thread_time()
        orjson.dumps(out)
        dump = min(dump, time.thread_time() - t)
    print(
        f"batch path: {best / 1000 * 1e6:.1f} us/step best of {calls} 1000-step batches (parse "
        f"{parse / 1000 * 1e6:.1f} us/step of it; the response's orjson {dump / 1000 * 1e6:.1f} us/step more)"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", action="store_true", help="print the cProfile top functions too")
    ap.add_argument("--batch", action="store_true", help="serve 1000-step batches through the batch handler")
    args = ap.parse_args()
    policy_zones, hot_zones = ("p1", "p2", "p3", "p4"), ("h1", "h2", "h3", "h4")
    action_replay.ZONES = policy_zones + hot_zones
    paths = {"policy": requests(policy_zones, 24.0), "fallback": requests(hot_zones, 27.0)}
    with action_replay.action_service() as actions:
        for name, reqs in paths.items():
            best, mean = timed(actions, reqs[:10_000])
            print(f"{name} path: {best:.1f} us/step best {CHUNK}-step chunk, {mean:.1f} us/step mean")
            if args.profile:
                prof = cProfile.Profile()
                prof.enable()
                for zone, req in reqs[10_000:]:
                    actions.act(zone, req)
                prof.disable()
                pstats.Stats(prof).sort_stats("tottime").print_stats(20)
        if args.batch:
            batch(actions, policy_zones)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
