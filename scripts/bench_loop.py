"""Does a big batch hold the event loop? Latency of spec posts and single actions while batches load the worker.

Starts the service (one uvicorn worker on a SQLite file, as ``scripts/bench_service.py`` does; loopback
only), creates ``--zones`` zones, then for ``--seconds`` (capped at 60) keeps ``--clients`` keep-alive
connections posting ``--zones``-step batches (every step a new control step) while two probes run side by
side: sequential spec posts (generate + DB write + activate) and sequential single actions. Prints each
probe's p50/p99 and the batch rate meanwhile; stops by itself.

    PYTHONPATH=$PWD .venv/bin/python scripts/bench_loop.py [--clients 4] [--zones 1000] [--seconds 20]
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_service as bench  # the service start-up, request builders and load generator


def probe(url: str, stop: Any, kind: str, out: Any) -> None:
    """Sequential spec posts or single actions (each a new step) until ``stop``; latencies (s) to ``out``.

    Run in a process of its own: a probe sharing the load generator's interpreter would measure that
    interpreter's GIL waits and collector pauses as the service's latency."""
    lat: list[float] = []
    with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {bench.KEY}"}, timeout=60) as c:
        i = 0
        while not stop.is_set():
            if kind == "spec":
                body = {"mu": {"server_units": 100 + i % 50}, "psi": {"temperature_setpoint": 22 + (i % 50) / 10},
                        "reason": f"loop bench {i}"}  # fmt: skip
                path, pause = f"/v1/zones/probe{i % 2}/specs", 0.05
            else:
                body = {"timestamp": float(bench.fresh_stamp()), "observation": bench.observation(i)}
                path, pause = f"/v1/zones/probe{2 + i % 2}/actions", 0.01
            t0 = time.perf_counter()
            c.post(path, json=body).raise_for_status()
            lat.append(time.perf_counter() - t0)
            i += 1
            stop.wait(pause)  # a probe, not a second load
    out.put((kind, lat))


def run_probes(url: str, meanwhile: Callable[[], object]) -> dict[str, list[float]]:
    """Both probes side by side (a process each) while ``meanwhile()`` runs; their latencies by probe."""
    ctx = multiprocessing.get_context("spawn")
    stop, out = ctx.Event(), ctx.Queue()
    kinds = {"spec": "spec post", "action": "single action"}
    probes = [ctx.Process(target=probe, args=(url, stop, kind, out)) for kind in kinds]
    for p in probes:
        p.start()
    time.sleep(1.0)  # the probes' interpreters start before the load does
    try:
        meanwhile()
    finally:
        stop.set()
        got = dict(out.get(timeout=60) for _ in probes)
        for p in probes:
            p.join()
    return {kinds[k]: got[k] for k in kinds}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clients", type=int, default=4, help="connections posting batches")
    ap.add_argument("--zones", type=int, default=1000, help="steps per batch (one zone each)")
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    seconds = min(args.seconds, 60.0)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        proc, url = bench.start(bench.models(tmp), tmp / "bench.db")
        try:
            c = httpx.Client(base_url=url, headers={"Authorization": f"Bearer {bench.KEY}"}, timeout=60)
            spec = {"mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24}, "reason": "bench"}
            for z in [f"bench{i}" for i in range(args.zones)] + [f"probe{i}" for i in range(4)]:
                c.put(f"/v1/zones/{z}", json={"family": "a", "spec": spec}).raise_for_status()
            host = url.removeprefix("http://").split(":")[0]
            batches = bench.batch_requests(host, args.zones)
            asyncio.run(bench.sustained(url, 2.0, 1, batches))  # warm: every zone served once
            n, dt, _ = asyncio.run(bench.sustained(url, seconds / 2, args.clients, batches))
            print(
                f"{args.clients} clients posting {args.zones}-step batches, alone: {n * args.zones / dt:.0f} zone-actions/s"
            )
            alone = run_probes(url, lambda: time.sleep(min(5.0, seconds / 3)))  # the baseline: no batches
            for kind, xs in alone.items():
                print(f"  HTTP {kind} alone: {bench.pct(xs)}")
            loaded: list[tuple[int, float]] = []
            lat = run_probes(
                url,
                lambda: loaded.append(asyncio.run(bench.sustained(url, seconds, args.clients, batches))[:2]),
            )
            n, dt = loaded[0]
            print(
                f"{args.clients} clients posting {args.zones}-step batches, with the probes: {n} batches in "
                f"{dt:.1f} s ({n * args.zones / dt:.0f} zone-actions/s)"
            )
            print(f"  HTTP spec post meanwhile: {bench.pct(lat['spec post'])}  (bar: p99 <= 100 ms)")
            print(f"  HTTP single action meanwhile: {bench.pct(lat['single action'])}  (bar: p99 <= 50 ms)")
        finally:
            proc.terminate()
            proc.wait(timeout=15)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
