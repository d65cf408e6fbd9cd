"""The emulator's REST client retries outages with backoff and surfaces real errors with the body."""

from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import ClassVar

import pytest

from plant.bms.client import ServiceClient, ServiceError


class Flaky(BaseHTTPRequestHandler):
    calls: ClassVar[list[tuple[str, str | None, str]]] = []
    fail_first = 2

    def log_message(self, *args: object) -> None:
        pass

    def _reply(self, status: int, body: object) -> None:
        data = json.dumps(body).encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def do_POST(self) -> None:
        length = int(self.headers.get("Content-Length", 0))
        body = self.rfile.read(length).decode()
        Flaky.calls.append((self.path, self.headers.get("X-API-Key"), body))
        if self.path.endswith("/bad/actions"):
            self._reply(422, {"code": "invalid_input", "message": "observation.it_power: expected 0..250 kW"})
        elif len(Flaky.calls) <= Flaky.fail_first:
            self._reply(503, {"code": "unavailable", "message": "starting"})
        else:
            self._reply(200, {"setpoints": {"supply_air_temperature_setpoint": 18.0}, "policy_id": "p1"})


@pytest.fixture
def server():
    Flaky.calls = []
    srv = ThreadingHTTPServer(("127.0.0.1", 0), Flaky)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{srv.server_port}"
    srv.shutdown()


def test_retries_503_then_succeeds_with_integrator_key(server: str) -> None:
    c = ServiceClient(server, operator_key="op", integrator_key="int", retry_for_s=5, backoff_max_s=0.05)
    out = c.post_action("z1", 1.0e9, {"zone_air_temperature": 24.0, "it_power": None})
    assert out["policy_id"] == "p1"
    assert c.stats.retries == 2 and len(Flaky.calls) == 3
    path, key, body = Flaky.calls[-1]
    assert path == "/v1/zones/z1/actions" and key == "int"
    sent = json.loads(body)
    assert sent["observation"]["it_power"] is None and sent["on_invalid"] == "fallback"


def test_client_error_is_not_retried_and_carries_message(server: str) -> None:
    c = ServiceClient(server, integrator_key="int", retry_for_s=5)
    with pytest.raises(ServiceError, match=r"HTTP 422: observation.it_power: expected 0..250 kW") as err:
        c.post_action("bad", 1.0e9, {})
    assert err.value.status == 422 and len(Flaky.calls) == 1


def test_unreachable_service_gives_up_after_retry_window() -> None:
    c = ServiceClient("http://127.0.0.1:9", retry_for_s=0.3, backoff_max_s=0.05)
    with pytest.raises(ConnectionError, match="unreachable"):
        c.post_spec("z1", psi={"temperature_setpoint": 24.0}, reason="test")
    assert c.stats.retries >= 2
