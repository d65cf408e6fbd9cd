"""Start, restart and stop the DCoPilot service as a child process (`python -m service serve`).

The plant never imports the service: it runs the service's own entry point, as an operator would, and
talks to it over HTTP.
"""

from __future__ import annotations

import logging
import os
import secrets
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Mapping
from pathlib import Path

import httpx

log = logging.getLogger("plant.bms")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def emulator_env(
    database_url: str, models_dir: Path, tag: str, extra: Mapping[str, str] | None = None
) -> tuple[dict[str, str], dict[str, str]]:
    """The `DCOPILOT_*` environment of a service the plant's tools start, and its keys (role -> key).

    Fresh operator and integrator keys (named ``<tag>-<role>``), no access log, and the zone's staleness
    clock (simulated time runs ahead of the wall clock); `extra` adds or overrides settings."""
    keys = {"operator": secrets.token_urlsafe(24), "integrator": secrets.token_urlsafe(24)}
    env = {
        "DCOPILOT_DATABASE_URL": database_url,
        "DCOPILOT_MODELS_DIR": str(models_dir.resolve()),
        "DCOPILOT_API_KEYS": ",".join(f"{role}:{tag}-{role}:{key}" for role, key in keys.items()),
        "DCOPILOT_ACCESS_LOG": "false",
        "DCOPILOT_STALENESS_CLOCK": "zone",
        **(extra or {}),
    }
    return env, keys


class ServiceProcess:
    """One service process on 127.0.0.1 with the given `DCOPILOT_*` environment."""

    def __init__(
        self, env: Mapping[str, str], log_path: Path, port: int | None = None, ready_timeout_s: float = 90.0
    ):
        self.port = port or free_port()
        self.env = {**os.environ, **env, "DCOPILOT_HOST": "127.0.0.1", "DCOPILOT_PORT": str(self.port)}
        self.log_path = log_path
        self.ready_timeout_s = ready_timeout_s
        self.proc: subprocess.Popen[bytes] | None = None
        self.restarts = 0
        self._restarter: threading.Thread | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> None:
        cmd = [sys.executable, "-m", "service", "serve", "--host", "127.0.0.1", "--port", str(self.port)]
        with self.log_path.open("ab") as fh:
            self.proc = subprocess.Popen(cmd, env=self.env, stdout=fh, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + self.ready_timeout_s
        why = ""  # the last /readyz answer: it names what keeps the service unready (a refused artefact, ...)
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"service exited with {self.proc.returncode}; see {self.log_path}")
            try:
                r = httpx.get(f"{self.url}/readyz", timeout=2.0)
                if r.status_code == 200:
                    log.info("service ready at %s (pid %d)", self.url, self.proc.pid)
                    return
                why = f": /readyz said {r.status_code} {r.text[:500]}"
            except httpx.TransportError:
                pass
            time.sleep(0.2)
        self.stop()
        raise RuntimeError(f"service not ready within {self.ready_timeout_s:.0f} s{why}; see {self.log_path}")

    def stop(self) -> None:
        restarter = self._restarter
        if restarter is not None and restarter is not threading.current_thread():
            restarter.join(timeout=self.ready_timeout_s)
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc = None

    def restart(self, background: bool = True) -> None:
        """Stop the process and start a new one on the same port and database (state comes from the DB).

        In the background (default) the caller keeps stepping and meets the outage as a real BMS would.
        """
        log.info("restarting the service (pid %s)", self.proc.pid if self.proc else None)
        self.stop()
        self.restarts += 1
        if background:
            self._restarter = threading.Thread(target=self.start, name="service-restart", daemon=True)
            self._restarter.start()
        else:
            self.start()

    def __enter__(self) -> ServiceProcess:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
