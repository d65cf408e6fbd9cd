"""Benchmark of the online service (loopback only, bounded, stops by itself).

Prints: in-process policy generation p50/p99; the floor (a bare FastAPI route with the same body, uvicorn
and load generator); HTTP spec-post p50/p99 idle and while actions saturate the worker; HTTP action
p50/p99; sustained actions/s on one uvicorn worker and its ratio to the floor; batch zone-actions/s. Beside
each rate, the server's CPU per request (from /proc: steadier than wall-clock rates on a shared machine)
and the CPU ratio to the floor. Every request is a new control step (fresh timestamps). Uses ``models/a``
when present, else a test artefact of the same architecture (main policy 64x64, hypernetwork 256x256).

    .venv/bin/python scripts/bench_service.py [--actions 3000] [--specs 300] [--seconds 8]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# serve-like: one BLAS thread (as `python -m service serve` sets), so the figures do not depend on how
# many cores other jobs leave free
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import httpx  # noqa: E402
import numpy as np  # noqa: E402
from fastapi import Request  # noqa: E402 - the floor route's annotation must resolve at module level

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
KEY = "bench-admin-key-0123456789"


def server_cpu(pid: int) -> float:
    """CPU seconds (user + system, all threads) the server process used so far (Linux /proc). On a shared
    machine a server's CPU per request is far steadier than its requests per wall second."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def pct(xs: list[float]) -> str:
    a = np.array(xs) * 1e3
    return f"p50 {np.percentile(a, 50):.3f} ms  p99 {np.percentile(a, 99):.3f} ms  (n={len(a)})"


def models(tmp: Path) -> Path:
    if (ROOT / "models" / "a" / "manifest.json").exists():
        return ROOT / "models"
    from plant.spec import get_family  # only the benchmark's artefact builder needs the plant's spec

    sys.path.insert(0, str(ROOT / "tests"))  # the untrained-artefact fixture (builds with torch)
    from artefact_fixtures import make_test_artefact

    make_test_artefact(tmp / "models" / "a", get_family("a").as_dict(), seed=0)
    return tmp / "models"


def bench_generation(models_dir: Path, n: int) -> None:
    from policy_artefact import load_artefact

    art = load_artefact(models_dir / "a")
    rng = np.random.default_rng(0)
    ts = []
    for _ in range(n):
        mu = {
            k: float(rng.uniform(lo, hi))
            for k, lo, hi in zip(art.mu_names, art.mu_low, art.mu_high, strict=True)
        }
        psi = {
            k: float(rng.uniform(lo, hi))
            for k, lo, hi in zip(art.psi_names, art.psi_low, art.psi_high, strict=True)
        }
        t0 = time.perf_counter()
        art.generate(mu, psi)
        ts.append(time.perf_counter() - t0)
    print(f"in-process generation ({art.spec.n_params} params): {pct(ts[n // 10 :])}")


def start(models_dir: Path, db: Path) -> tuple[subprocess.Popen, str]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {
        **os.environ,
        "DCOPILOT_DATABASE_URL": f"sqlite:///{db}",
        "DCOPILOT_MODELS_DIR": str(models_dir),
        "DCOPILOT_API_KEYS": f"admin:bench:{KEY}",
        "DCOPILOT_ACCESS_LOG": "false",
    }
    cmd = [
        sys.executable,
        "-m",
        "service",
        "serve",
        "--host",
        "127.0.0.1",
        "--port",
        str(port),
        "--log-level",
        "warning",
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env)
    url = f"http://127.0.0.1:{port}"
    for _ in range(300):
        try:
            if httpx.get(url + "/readyz", timeout=0.5).status_code == 200:
                return proc, url
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise SystemExit("service did not start")


def serve_floor(port: int) -> None:
    """The floor: a bare FastAPI route on the same uvicorn as ``serve``, reading the same body and
    answering a constant; what any FastAPI service pays per request before doing any work."""
    import uvicorn
    from fastapi import FastAPI
    from fastapi.responses import Response

    app = FastAPI()
    answer = json.dumps({"mode": "policy", "setpoints": {"supply_air_temperature_setpoint": 18.0}}).encode()

    @app.post("/v1/zones/{zone_id}/actions")
    async def bare(zone_id: str, request: Request) -> Response:
        await request.body()
        return Response(answer, media_type="application/json")

    uvicorn.run(app, host="127.0.0.1", port=port, log_level="warning", access_log=False)


def start_floor() -> tuple[subprocess.Popen, str]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([sys.executable, __file__, "--serve-floor", str(port)], cwd=ROOT)
    url = f"http://127.0.0.1:{port}"
    for _ in range(300):
        try:
            httpx.post(url + "/v1/zones/x/actions", content=b"{}", timeout=0.5)
            return proc, url
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise SystemExit("floor server did not start")


def observation(i: int) -> dict[str, float]:
    return {
        "zone_air_temperature": 23.5 + 0.5 * np.sin(i / 10),
        "supply_air_temperature": 18.0,
        "it_power": 95.0,
        "workload_utilisation": 0.55,
        "workload_next": 0.6,
        "outdoor_dry_bulb": 27.0,
        "outdoor_wet_bulb": 21.0,
        "time_of_day_sin": 0.3,
        "time_of_day_cos": 0.95,
    }


# Every request is a new control step: a repeated (zone, timestamp) is answered from the service's replay
# memory (service/actions/replay.py) and would measure that instead. Requests are pre-serialised with this
# placeholder where the timestamp goes; the load generator writes a fresh one (same width) into each.
STAMP = b"%STAMP%%%%%%%%%%%"
_clock = {"t": 0.0, "n": 0}


def fresh_stamp() -> bytes:
    """A timestamp no request of this run had: the wall clock at the start plus 10 us per request."""
    if not _clock["t"]:
        _clock["t"] = float(int(time.time()))
    _clock["n"] += 1
    out = f"{_clock['t'] + _clock['n'] * 1e-5:.6f}".encode()
    assert len(out) == len(STAMP)
    return out


def _stamped(body: dict[str, object]) -> bytes:
    return json.dumps(body).encode().replace(b'"@T"', STAMP)


def action_requests(host: str) -> list[bytes]:
    """64 single-step requests over 4 zones (the same bytes for the service and the floor)."""
    return [
        _post(
            host,
            f"/v1/zones/bench{i % 4}/actions",
            _stamped({"timestamp": "@T", "observation": observation(i)}),
        )
        for i in range(64)
    ]


def batch_requests(host: str, zones: int) -> list[bytes]:
    out = []
    for k in range(4):
        steps = [
            {"zone_id": f"bench{z}", "timestamp": "@T", "observation": observation(z + k)}
            for z in range(zones)
        ]
        out.append(_post(host, "/v1/actions/batch", _stamped({"steps": steps})))
    return out


def _post(host: str, path: str, body: bytes) -> bytes:
    head = (
        f"POST {path} HTTP/1.1\r\nHost: {host}\r\nAuthorization: Bearer {KEY}\r\n"
        f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n"
    )
    return head.encode() + body


async def sustained(
    url: str, seconds: float, concurrency: int, requests: list[bytes] | None = None
) -> tuple[int, float, float]:
    """Keep-alive HTTP/1.1 over raw asyncio streams with pre-serialised requests.

    The load generator shares the machine's cores with the server, so it must be cheap: an httpx client
    costs about as much CPU per request as the server does. Returns (requests, wall s, client CPU s).
    """
    host, port = url.removeprefix("http://").split(":")
    requests = requests or action_requests(host)
    done = 0
    deadline = time.perf_counter() + seconds

    async def worker(w: int) -> None:
        nonlocal done
        reader, writer = await asyncio.open_connection(host, int(port))
        i = w
        while time.perf_counter() < deadline:
            writer.write(requests[i % len(requests)].replace(STAMP, fresh_stamp()))
            head = await reader.readuntil(b"\r\n\r\n")
            if not head.startswith(b"HTTP/1.1 200"):
                raise RuntimeError(head.decode(errors="replace"))
            length = next(
                int(line.split(b":")[1])
                for line in head.split(b"\r\n")
                if line.lower().startswith(b"content-length")
            )
            await reader.readexactly(length)
            done += 1
            i += 1
        writer.close()

    t0, c0 = time.perf_counter(), time.process_time()
    await asyncio.gather(*(worker(w) for w in range(concurrency)))
    return done, time.perf_counter() - t0, time.process_time() - c0


def spec_posts(c: httpx.Client, n: int, zones: int) -> list[float]:
    ts = []
    for i in range(n):
        body = {
            "mu": {"server_units": 100 + (i % 50)},
            "psi": {"temperature_setpoint": 22 + (i % 50) / 10},
            "reason": f"benchmark post {i}",
        }
        t0 = time.perf_counter()
        c.post(f"/v1/zones/bench{i % zones}/specs", json=body).raise_for_status()
        ts.append(time.perf_counter() - t0)
    return ts


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--generations", type=int, default=5000)
    ap.add_argument("--specs", type=int, default=300)
    ap.add_argument("--actions", type=int, default=3000)
    ap.add_argument("--seconds", type=float, default=8.0, help="each sustained phase (capped at 60)")
    ap.add_argument("--concurrency", type=int, default=8)
    ap.add_argument("--batch-zones", type=int, default=200, help="zones (steps) per batch call")
    ap.add_argument("--serve-floor", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.serve_floor is not None:
        serve_floor(args.serve_floor)
        return 0
    seconds = min(args.seconds, 60.0)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        models_dir = models(tmp)
        bench_generation(models_dir, args.generations)
        floor_proc, floor_url = start_floor()
        try:
            c0 = server_cpu(floor_proc.pid)
            n, dt, _ = asyncio.run(sustained(floor_url, seconds, args.concurrency))
            floor, floor_cpu = n / dt, (server_cpu(floor_proc.pid) - c0) / n
            print(
                f"floor: bare FastAPI route, same body, uvicorn and load generator: {floor:.0f} requests/s, "
                f"{floor_cpu * 1e6:.0f} us of server CPU per request"
            )
        finally:
            floor_proc.terminate()
            floor_proc.wait(timeout=15)
        proc, url = start(models_dir, tmp / "bench.db")
        try:
            c = httpx.Client(base_url=url, headers={"Authorization": f"Bearer {KEY}"}, timeout=30)
            spec = {"mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24}, "reason": "bench"}
            for z in range(max(4, args.batch_zones)):
                c.put(f"/v1/zones/bench{z}", json={"family": "a", "spec": spec}).raise_for_status()
            ts = spec_posts(c, args.specs, 4)
            print(f"HTTP spec post, idle (generate + DB write + activate): {pct(ts[10:])}")
            ts = []
            for i in range(args.actions):
                body = {"timestamp": float(fresh_stamp()), "observation": observation(i)}
                t0 = time.perf_counter()
                c.post(f"/v1/zones/bench{i % 4}/actions", json=body).raise_for_status()
                ts.append(time.perf_counter() - t0)
            print(f"HTTP action (sequential, keep-alive): {pct(ts[100:])}")
            c0 = server_cpu(proc.pid)
            n, dt, cpu = asyncio.run(sustained(url, seconds, args.concurrency))
            action_cpu = (server_cpu(proc.pid) - c0) / n
            print(
                f"sustained actions: {n / dt:.0f} actions/s ({n} in {dt:.1f} s, {args.concurrency} concurrent "
                f"keep-alive connections, one worker; the load generator used {cpu / dt:.0%} of a core); "
                f"ratio to the floor: {n / dt / floor:.2f}"
            )
            print(
                f"  server CPU per action: {action_cpu * 1e6:.0f} us (recorder thread included); "
                f"CPU ratio to the floor ({floor_cpu * 1e6:.0f} us): {floor_cpu / action_cpu:.2f}"
            )
            host = url.removeprefix("http://").split(":")[0]
            batches = batch_requests(host, args.batch_zones)
            c0 = server_cpu(proc.pid)
            n, dt, _ = asyncio.run(sustained(url, seconds, 2, batches))
            batch_cpu = server_cpu(proc.pid) - c0
            print(
                f"batch actions: {n * args.batch_zones / dt:.0f} zone-actions/s ({n} calls of "
                f"{args.batch_zones} steps in {dt:.1f} s, 2 connections, one worker); "
                f"{n * args.batch_zones / batch_cpu:.0f} zone-actions per server CPU second"
            )
            saturated: list[float] = []

            def post_while_saturated() -> None:
                time.sleep(1.0)
                with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {KEY}"}, timeout=30) as c2:
                    saturated.extend(spec_posts(c2, max(20, args.specs // 5), 4))

            import threading

            poster = threading.Thread(target=post_while_saturated)
            poster.start()
            n, dt, _ = asyncio.run(sustained(url, seconds, args.concurrency))
            poster.join()
            print(
                f"HTTP spec post while {args.concurrency} connections saturate the worker with actions "
                f"({n / dt:.0f} actions/s meanwhile): {pct(saturated)}"
            )
            m = c.get("/metrics").text
            line = [x for x in m.splitlines() if x.startswith("dcopilot_action_compute_seconds_sum")]
            cnt = [x for x in m.splitlines() if x.startswith("dcopilot_action_compute_seconds_count")]
            if line and cnt:
                mean_us = float(line[0].split()[-1]) / float(cnt[0].split()[-1]) * 1e6
                print(f"in-service action compute (policy forward + safety layer), mean: {mean_us:.1f} us")
        finally:
            proc.terminate()
            proc.wait(timeout=15)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
