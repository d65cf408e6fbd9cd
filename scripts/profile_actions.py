"""In-process cost of one control step (:meth:`ActionService.act`, no HTTP), policy and fallback paths.

Serves 10,000 steps of zones inside their band (the policy acts: forward, clamp, rate limit, envelope)
and 10,000 of zones held hot (the fallback law acts), against the committed ``models/a`` artefact, and
prints the best 400-step chunk's mean per step in thread CPU time (the least disturbed by other jobs on a
shared machine) beside the mean over all. ``--profile`` adds the cProfile top functions of each path (over
2,000 further steps, so the policy path stays on the policy). ``--batch`` also serves 1000-step batches
through the batch route's handler (body parse, every step, the response's serialisation; no HTTP) and
prints the thread CPU per step and the parse and serialisation shares. ``--asgi`` drives the whole app
(middlewares, routing, auth by API key, body, response) with raw ASGI messages, no server and no socket,
beside a bare FastAPI route answering a constant (the benchmark's floor, minus uvicorn), and prints the
thread CPU per request of each (``--profile`` adds the action route's cProfile top functions).

    PYTHONPATH=$PWD .venv/bin/python scripts/profile_actions.py [--profile] [--batch] [--asgi]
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
from fastapi import Request  # noqa: E402 - the floor route's annotation must resolve at module level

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


KEY = "dcp_profile_key_0123456789"


def asgi_call(app: Any, path: str, body: bytes, key: str = KEY) -> Any:
    """One raw ASGI POST of ``body`` (a coroutine; the response's status and bytes land in ``out``)."""
    headers = [
        (b"host", b"127.0.0.1"),
        (b"content-type", b"application/json"),
        (b"content-length", str(len(body)).encode()),
        (b"x-api-key", key.encode()),
    ]
    scope = {
        "type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST",
        "scheme": "http", "path": path, "raw_path": path.encode(), "root_path": "", "query_string": b"",
        "headers": headers, "client": ("127.0.0.1", 5000), "server": ("127.0.0.1", 8000), "state": {},
    }  # fmt: skip
    out: list[Any] = []

    async def receive() -> dict[str, Any]:
        return {"type": "http.request", "body": body, "more_body": False}

    async def send(message: dict[str, Any]) -> None:
        out.append(message.get("status", message.get("body")))

    async def call() -> list[Any]:
        await app(dict(scope), receive, send)
        return out

    return call()


def floor_app() -> Any:
    """The benchmark's floor route (``scripts/bench_service.py``): reads the body, answers a constant."""
    from fastapi import FastAPI
    from fastapi.responses import Response

    app = FastAPI()
    answer = orjson_dumps({"mode": "policy", "setpoints": {"supply_air_temperature_setpoint": 18.0}})

    async def bare(zone_id: str, request: Request) -> Response:
        await request.body()
        return Response(answer, media_type="application/json")

    app.add_api_route("/v1/zones/{zone_id}/actions", bare, methods=["POST"])
    return app


def orjson_dumps(x: Any) -> bytes:
    import orjson

    return orjson.dumps(x)


def asgi(profile: bool, n: int = 3000) -> None:
    """Thread CPU per request through the whole app (raw ASGI) and through the floor route."""
    import asyncio
    import tempfile

    from fastapi.testclient import TestClient

    from service.app import create_app
    from service.settings import Settings

    zones = ("a1", "a2", "a3", "a4")
    t0 = action_replay.T0 + 50_000 * action_replay.STEP
    bodies = [
        (f"/v1/zones/{zones[i % 4]}/actions", orjson_dumps({
            "timestamp": t0 + action_replay.STEP * i,
            "observation": action_replay._obs(i, 24.0 + 0.3 * math.sin(i / 5), 17.5)}))
        for i in range(n)
    ]  # fmt: skip
    with tempfile.TemporaryDirectory() as d:
        settings = Settings(
            database_url=f"sqlite:///{Path(d) / 'asgi.db'}",
            models_dir=ROOT / "models",
            api_keys=f"admin:profile:{KEY}",
            step_flush_interval_s=60.0,  # the recorder's thread stays out of this thread's CPU anyway
        )
        with TestClient(create_app(settings), headers={"X-API-Key": KEY}) as client:
            spec = {"mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24}, "reason": "asgi"}
            for z in zones:
                client.put(f"/v1/zones/{z}", json={"family": "a", "spec": spec}).raise_for_status()
            app = client.app
            floor = floor_app()

            async def run(target: Any, reqs: list[tuple[str, bytes]]) -> float:
                best = math.inf
                for c in range(0, len(reqs), CHUNK):
                    chunk = reqs[c : c + CHUNK]
                    t = time.thread_time()
                    for path, body in chunk:
                        out = await asgi_call(target, path, body)
                        assert out[0] == 200, out
                    best = min(best, (time.thread_time() - t) / len(chunk))
                return best * 1e6

            loop = asyncio.new_event_loop()
            floor_us = loop.run_until_complete(run(floor, bodies[: n // 2]))
            app_us = loop.run_until_complete(run(app, bodies[: n // 2]))
            print(f"asgi: action route {app_us:.1f} us/request, floor route {floor_us:.1f} us/request "
                  f"(thread CPU, best {CHUNK}-request chunk, no server)")  # fmt: skip
            if profile:
                prof = cProfile.Profile()
                prof.enable()
                loop.run_until_complete(run(app, bodies[n // 2 :]))
                prof.disable()
                pstats.Stats(prof).sort_stats("tottime").print_stats(25)
            loop.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", action="store_true", help="print the cProfile top functions too")
    ap.add_argument("--batch", action="store_true", help="serve 1000-step batches through the batch handler")
    ap.add_argument("--asgi", action="store_true", help="the whole app over raw ASGI, beside the floor")
    args = ap.parse_args()
    if args.asgi:
        asgi(args.profile)
        return 0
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
