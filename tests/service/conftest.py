"""Fixtures of the service tests: test artefacts, API keys and real service processes over HTTP."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))  # svc_testlib (tests use --import-mode=importlib)
KEYS = {
    "operator": "op-test-key-0123456789",
    "integrator": "int-test-key-0123456789",
    "viewer": "view-test-key-0123456789",
    "admin": "admin-test-key-0123456789",
}
ENV_KEYS = ",".join(f"{r}:{r}:{k}" for r, k in KEYS.items())  # role:name:key


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ServiceProcess:
    """``python -m service serve`` on 127.0.0.1 and a random port, with its own environment."""

    def __init__(
        self, database_url: str, models_dir: Path, log: Path, log_level: str = "warning", **env: str
    ) -> None:
        self.port = free_port()
        self.log_level = log_level  # uvicorn's --log-level (its access lines need "info")
        self.url = f"http://127.0.0.1:{self.port}"
        self.env = {
            **os.environ,
            "DCOPILOT_DATABASE_URL": database_url,
            "DCOPILOT_MODELS_DIR": str(models_dir),
            "DCOPILOT_API_KEYS": ENV_KEYS,
            "DCOPILOT_ACCESS_LOG": "false",
            **env,
        }
        self.log = log
        self.proc: subprocess.Popen | None = None

    def start(self, timeout: float = 30.0) -> ServiceProcess:
        with open(self.log, "ab") as f:
            self.proc = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "service",
                    "serve",
                    "--port",
                    str(self.port),
                    "--log-level",
                    self.log_level,
                ],
                cwd=ROOT,
                env=self.env,
                stdout=f,
                stderr=subprocess.STDOUT,
            )
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"service exited: {self.log.read_text()[-3000:]}")
            try:
                if httpx.get(self.url + "/healthz", timeout=0.5).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        raise RuntimeError(f"service did not start: {self.log.read_text()[-3000:]}")

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc = None

    def client(self, role: str | None = "admin") -> httpx.Client:
        headers = {"Authorization": f"Bearer {KEYS[role]}"} if role else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=30.0)


@pytest.fixture(scope="session")
def models_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Untrained test artefacts for families a and c (fast, deterministic)."""
    from artefact_fixtures import make_test_artefact
    from svc_testlib import family_dict

    root = tmp_path_factory.mktemp("models")
    for fam in ("a", "c"):
        make_test_artefact(
            root / fam,
            family_dict(fam),
            seed=1,
            hidden=(32, 32),
            hyper_hidden=(64, 64),
            mu_estimator={"kind": "linear_power", "idle_kw_per_unit": 0.5, "peak_kw_per_unit": 1.0},
        )
    return root


@pytest.fixture()
def sqlite_url(tmp_path: Path) -> str:
    return f"sqlite:///{tmp_path / 'registry.db'}"


@pytest.fixture()
def start_service(tmp_path: Path) -> Iterator:
    started: list[ServiceProcess] = []

    def start(database_url: str, models: Path, log_level: str = "warning", **env: str) -> ServiceProcess:
        svc = ServiceProcess(database_url, models, tmp_path / f"service-{len(started)}.log", log_level, **env)
        started.append(svc)
        return svc.start()

    yield start
    for svc in started:
        svc.stop()


@pytest.fixture()
def service(start_service, sqlite_url: str, models_dir: Path) -> ServiceProcess:
    return start_service(sqlite_url, models_dir)


@pytest.fixture(scope="module")
def shared_service(tmp_path_factory: pytest.TempPathFactory, models_dir: Path) -> Iterator[ServiceProcess]:
    """One service per test module (start-up costs ~1.5 s), on its own SQLite file."""
    d = tmp_path_factory.mktemp("svc")
    svc = ServiceProcess(f"sqlite:///{d / 'registry.db'}", models_dir, d / "service.log").start()
    yield svc
    svc.stop()
