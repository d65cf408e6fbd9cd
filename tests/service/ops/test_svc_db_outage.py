"""A real PostgreSQL cluster, started by the test on its own port, stopped and then frozen (SIGSTOP) while
actions stream in: no action fails, spec posts get 503 with Retry-After, /readyz says not ready within
5 s, /healthz keeps answering, and every step record reaches the database after recovery."""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import httpx
import pytest
from conftest import KEYS, free_port
from sqlalchemy import create_engine, text
from svc_testlib import make_zone, obs_a


def _pg_bin() -> Path:
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/pg_ctl"))
    if not found:
        pytest.skip("no PostgreSQL server binaries under /usr/lib/postgresql/*/bin (apt install postgresql)")
    return Path(found[-1]).parent


class Cluster:
    """initdb + pg_ctl on a free port in a temporary directory (trust auth, loopback only). As root (a CI
    container) the server runs as the ``postgres`` user, since PostgreSQL refuses to run as root."""

    def __init__(self) -> None:
        self.bin, self.port = _pg_bin(), free_port()
        self.root = Path(tempfile.mkdtemp(prefix="dcopilot-pg-"))
        self.prefix: list[str] = []
        if os.geteuid() == 0:
            try:
                pw = pwd.getpwnam("postgres")
            except KeyError:
                pytest.skip("running as root and there is no 'postgres' user to run the server as")
            os.chown(self.root, pw.pw_uid, pw.pw_gid)
            self.prefix = ["runuser", "-u", "postgres", "--"]
        self.data, self.log = self.root / "pgdata", self.root / "pg.log"
        self._run(
            [
                "initdb",
                "-D",
                str(self.data),
                "-A",
                "trust",
                "-U",
                "postgres",
                "-E",
                "UTF8",
                "--locale=C",
                "--no-sync",
            ]
        )
        self.url = f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/postgres"

    def _run(self, argv: list[str], check: bool = True) -> None:
        cmd = [*self.prefix, str(self.bin / argv[0]), *argv[1:]]
        subprocess.run(
            cmd, check=check, capture_output=True, env={**os.environ, "LC_ALL": "C"}, cwd=self.root
        )

    def start(self) -> None:
        opts = f"-p {self.port} -k {self.root} -c listen_addresses=127.0.0.1 -c fsync=off"
        self._run(["pg_ctl", "-D", str(self.data), "-l", str(self.log), "-o", opts, "-w", "start"])

    def stop(self) -> None:
        self._run(["pg_ctl", "-D", str(self.data), "-m", "fast", "-w", "stop"], check=False)

    def remove(self) -> None:
        shutil.rmtree(self.root, ignore_errors=True)

    def pids(self) -> list[int]:
        postmaster = int((self.data / "postmaster.pid").read_text().split()[0])
        children = subprocess.run(["pgrep", "-P", str(postmaster)], capture_output=True, text=True)
        return [postmaster, *map(int, children.stdout.split())]

    def signal_all(self, sig: int) -> None:
        for pid in self.pids():
            os.kill(pid, sig)


class Traffic:
    """Actions for a few zones in a loop on one keep-alive connection; every outcome is kept."""

    def __init__(self, url: str, zones: list[str]) -> None:
        self.client = httpx.Client(
            base_url=url, headers={"Authorization": f"Bearer {KEYS['integrator']}"}, timeout=10.0
        )
        self.zones, self.ok, self.errors = zones, 0, []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        k = 0
        while not self._stop.is_set():
            zone = self.zones[k % len(self.zones)]
            k += 1
            try:
                r = self.client.post(
                    f"/v1/zones/{zone}/actions", json={"timestamp": time.time(), "observation": obs_a()}
                )
                if r.status_code == 200:
                    self.ok += 1
                else:
                    self.errors.append((r.status_code, r.text[:200]))
            except httpx.HTTPError as exc:
                self.errors.append((0, repr(exc)))
            time.sleep(0.01)

    def __enter__(self) -> Traffic:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(15)
        self.client.close()


def _wait(pred, timeout: float, step: float = 0.1) -> float:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return time.monotonic() - t0
        time.sleep(step)
    raise AssertionError(f"not within {timeout} s")


def _not_ready(c: httpx.Client) -> bool:
    r = c.get("/readyz", timeout=2.0)
    return r.status_code == 503 and not r.json()["ready"]


def _outage_checks(svc, c: httpx.Client) -> None:
    """During an outage: /readyz not ready within 5 s, /healthz fine, spec posts 503 with Retry-After."""
    took = _wait(lambda: _not_ready(c), 5.0)
    print(f"readyz not ready after {took:.2f} s")
    t0 = time.monotonic()
    assert c.get("/healthz", timeout=2.0).status_code == 200
    assert time.monotonic() - t0 < 0.5
    r = c.post(
        "/v1/zones/out0/specs",
        json={"psi": {"temperature_setpoint": 25.0}, "reason": "during the outage"},
        timeout=5.0,
    )
    assert r.status_code == 503, r.text
    assert r.json()["error"]["code"] == "unavailable" and int(r.headers["retry-after"]) >= 1


@pytest.mark.slow
def test_actions_survive_a_stopped_and_a_frozen_postgres(tmp_path, start_service, models_dir) -> None:
    if shutil.which("pgrep") is None:
        pytest.skip("pgrep is needed to freeze the cluster's processes")
    pg = Cluster()
    pg.start()
    try:
        svc = start_service(pg.url, models_dir, DCOPILOT_STEP_FLUSH_INTERVAL_S="0.1")
        c = svc.client("admin")
        zones = [f"out{i}" for i in range(3)]
        for z in zones:
            make_zone(c, z)
        with Traffic(svc.url, zones) as traffic:
            time.sleep(1.0)
            pg.stop()  # stopped: connections refused
            _outage_checks(svc, c)
            time.sleep(1.0)
            pg.start()
            _wait(lambda: c.get("/readyz").status_code == 200, 15.0)
            pg.signal_all(signal.SIGSTOP)  # frozen: connections accepted, nothing answers
            try:
                _outage_checks(svc, c)
                time.sleep(1.0)
            finally:
                pg.signal_all(signal.SIGCONT)
            _wait(lambda: c.get("/readyz").status_code == 200, 15.0)
            time.sleep(0.5)
        print(f"actions served {traffic.ok}, errors {len(traffic.errors)}")
        assert traffic.errors == [] and traffic.ok > 50
        engine = create_engine(pg.url)

        def stored() -> int:
            with engine.connect() as conn:
                return conn.execute(text("SELECT count(*) FROM action_steps")).scalar_one()

        _wait(lambda: stored() == traffic.ok, 15.0, 0.5)  # every served step, none lost
        metrics = c.get("/metrics").text
        assert "dcopilot_step_record_write_failures_total" in metrics
        assert 'dcopilot_policy_version_checks_total{result="skipped"}' in metrics
        engine.dispose()
    finally:
        if (pg.data / "postmaster.pid").exists():
            pg.signal_all(signal.SIGCONT)
        pg.stop()
        pg.remove()
