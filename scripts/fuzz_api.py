"""Schema fuzzing: schemathesis against the committed openapi.yaml and a live service on 127.0.0.1.

Starts ``python -m service serve`` on a free loopback port with a fresh SQLite registry and the committed
``models/``, creates a zone with an active spec (so paths can hit real objects), then runs schemathesis
with every phase (examples, coverage, fuzzing, stateful) and ``--max-examples`` per operation, as an
admin. The checks are the contract: no server error, status codes / content types / headers / bodies as
openapi.yaml says. Exit status 0 only when nothing failed. Run it before every release::

    .venv/bin/python scripts/fuzz_api.py                      # 100 examples per operation
    .venv/bin/python scripts/fuzz_api.py --max-examples 20 --max-time 90   # the quick version (tests)

Bounded: ``--max-time`` (default 600 s) caps the whole schemathesis run; requests time out after 10 s.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
KEY = "fuzz-admin-key-0123456789"
CHECKS = (
    "not_a_server_error,status_code_conformance,content_type_conformance,"
    "response_headers_conformance,response_schema_conformance"
)


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(tmp: Path, models: Path) -> tuple[subprocess.Popen, str]:
    port = _port()
    env = {
        **os.environ,
        "DCOPILOT_DATABASE_URL": f"sqlite:///{tmp / 'fuzz.db'}",
        "DCOPILOT_MODELS_DIR": str(models),
        "DCOPILOT_API_KEYS": f"admin:fuzz:{KEY}",
        "DCOPILOT_ACCESS_LOG": "false",
        "DCOPILOT_ACTIONS_ON_INVALID": "fallback",
    }
    log = open(tmp / "service.log", "wb")  # noqa: SIM115 - lives as long as the process
    proc = subprocess.Popen(
        [sys.executable, "-m", "service", "serve", "--port", str(port), "--log-level", "warning"],
        cwd=ROOT,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    url = f"http://127.0.0.1:{port}"
    for _ in range(300):
        try:
            if httpx.get(url + "/healthz", timeout=0.5).status_code == 200:
                return proc, url
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise SystemExit(f"service did not start: {(tmp / 'service.log').read_text()[-2000:]}")


def _seed(url: str) -> None:
    headers = {"Authorization": f"Bearer {KEY}"}
    body = {
        "family": "a",
        "spec": {"mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24}, "reason": "fuzz seed"},
    }
    r = httpx.put(f"{url}/v1/zones/zone1", json=body, headers=headers, timeout=10)
    r.raise_for_status()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--max-examples", type=int, default=100, help="per operation and phase (default 100)")
    ap.add_argument("--max-time", type=int, default=600, help="time budget of the whole run, s")
    ap.add_argument("--models-dir", default=str(ROOT / "models"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--report-dir", default=None, help="write schemathesis' JUnit report here")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="dcopilot-fuzz-") as d:
        tmp = Path(d)
        proc, url = _start(tmp, Path(args.models_dir))
        try:
            _seed(url)
            cmd = [
                str(Path(sys.executable).with_name("schemathesis")),
                "run",
                str(ROOT / "openapi.yaml"),
                "--url",
                url,
                "--phases",
                "examples,coverage,fuzzing,stateful",
                "--max-examples",
                str(args.max_examples),
                "--max-time",
                str(args.max_time),
                "--checks",
                CHECKS,
                "--header",
                f"Authorization: Bearer {KEY}",
                "--request-timeout",
                "10",
                "--seed",
                str(args.seed),
                "--workers",
                "1",
                "--suppress-health-check",
                "all",
                "--no-color",
            ]
            if args.report_dir:
                cmd += ["--report", "junit", "--report-dir", args.report_dir]
            t0 = time.monotonic()
            rc = subprocess.run(cmd, cwd=ROOT).returncode
            print(f"schemathesis exit {rc} after {time.monotonic() - t0:.0f} s against {url}")
            errors = [ln for ln in (tmp / "service.log").read_text().splitlines() if "Traceback" in ln]
            print(f"server tracebacks in the service log: {len(errors)}")
            return rc if not errors else max(rc, 1)
        finally:
            proc.terminate()
            proc.wait(timeout=15)


if __name__ == "__main__":
    raise SystemExit(main())
