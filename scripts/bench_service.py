"""Benchmark of the online service (loopback only, bounded, stops by itself).

Prints: in-process policy generation p50/p99, HTTP spec-post p50/p99 (incl. the DB write), HTTP action
p50/p99 and sustained actions/s on one uvicorn worker. Uses ``models/a`` when present, else a test
artefact of the same architecture (main policy 64x64, hypernetwork 256x256).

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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
KEY = "bench-admin-key-0123456789"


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


async def sustained(url: str, seconds: float, concurrency: int) -> tuple[int, float, float]:
    """Keep-alive HTTP/1.1 over raw asyncio streams with pre-serialised requests.

    The load generator shares the machine's cores with the server, so it must be cheap: an httpx client
    costs about as much CPU per request as the server does. Returns (requests, wall s, client CPU s).
    """
    host, port = url.removeprefix("http://").split(":")
    stamp = time.time()
    requests = []
    for i in range(64):
        body = json.dumps({"timestamp": stamp, "observation": observation(i)}).encode()
        requests.append(
            (
                f"POST /v1/zones/bench{i % 4}/actions HTTP/1.1\r\nHost: {host}\r\n"
                f"Authorization: Bearer {KEY}\r\nContent-Type: application/json\r\n"
                f"Content-Length: {len(body)}\r\n\r\n"
            ).encode()
            + body
        )
    done = 0
    deadline = time.perf_counter() + seconds

    async def worker(w: int) -> None:
        nonlocal done
        reader, writer = await asyncio.open_connection(host, int(port))
        i = w
        while time.perf_counter() < deadline:
            writer.write(requests[i % len(requests)])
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--generations", type=int, default=5000)
    ap.add_argument("--specs", type=int, default=300)
    ap.add_argument("--actions", type=int, default=3000)
    ap.add_argument("--seconds", type=float, default=8.0, help="sustained-throughput phase (capped at 60)")
    ap.add_argument("--concurrency", type=int, default=8)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        models_dir = models(tmp)
        bench_generation(models_dir, args.generations)
        proc, url = start(models_dir, tmp / "bench.db")
        try:
            c = httpx.Client(base_url=url, headers={"Authorization": f"Bearer {KEY}"})
            for z in range(4):
                c.put(f"/v1/zones/bench{z}", json={"family": "a"}).raise_for_status()
            ts = []
            for i in range(args.specs):
                body = {
                    "mu": {"server_units": 100 + (i % 50)},
                    "psi": {"temperature_setpoint": 22 + (i % 50) / 10},
                    "reason": f"benchmark post {i}",
                }
                t0 = time.perf_counter()
                c.post(f"/v1/zones/bench{i % 4}/specs", json=body).raise_for_status()
                ts.append(time.perf_counter() - t0)
            print(f"HTTP spec post (generate + DB write + activate): {pct(ts[10:])}")
            ts = []
            for i in range(args.actions):
                body = {"timestamp": time.time(), "observation": observation(i)}
                t0 = time.perf_counter()
                c.post(f"/v1/zones/bench{i % 4}/actions", json=body).raise_for_status()
                ts.append(time.perf_counter() - t0)
            print(f"HTTP action (sequential, keep-alive): {pct(ts[100:])}")
            n, dt, cpu = asyncio.run(sustained(url, min(args.seconds, 60.0), args.concurrency))
            print(
                f"sustained actions: {n / dt:.0f} actions/s ({n} in {dt:.1f} s, {args.concurrency} concurrent "
                f"keep-alive connections, one worker; the load generator used {cpu / dt:.0%} of a core)"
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
