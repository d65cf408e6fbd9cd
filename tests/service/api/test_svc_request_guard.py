"""Request limits and malformed requests over real HTTP: 413 before reading, 401 before reading, 422 for
bodies the JSON parser cannot take, 422 for ids past 64 bits, and a 500 that keeps the connection."""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import pytest
from conftest import KEYS
from svc_testlib import make_zone

MB = 1024 * 1024


def rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError("no VmRSS")


def read_response(sock: socket.socket, timeout: float = 10.0) -> tuple[int, dict[str, str], bytes]:
    """One HTTP/1.1 response (Content-Length framed) from ``sock``."""
    sock.settimeout(timeout)
    buf = b""
    while b"\r\n\r\n" not in buf:
        chunk = sock.recv(65536)
        if not chunk:
            raise ConnectionError(f"closed before a response: {buf!r}")
        buf += chunk
    head, _, rest = buf.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split()[1])
    headers = {k.strip().lower(): v.strip() for k, _, v in (ln.partition(":") for ln in lines[1:])}
    n = int(headers.get("content-length", "0"))
    while len(rest) < n:
        chunk = sock.recv(65536)
        if not chunk:
            break
        rest += chunk
    return status, headers, rest[:n]


def connect(url: str) -> socket.socket:
    host, port = url.removeprefix("http://").split(":")
    return socket.create_connection((host, int(port)), timeout=10)


def request_head(method: str, path: str, headers: dict[str, str]) -> bytes:
    lines = [f"{method} {path} HTTP/1.1", "Host: test", *(f"{k}: {v}" for k, v in headers.items())]
    return ("\r\n".join(lines) + "\r\n\r\n").encode()


AUTH = {"Authorization": f"Bearer {KEYS['integrator']}", "Content-Type": "application/json"}


def test_large_body_with_length_is_refused_before_reading(shared_service) -> None:
    pid = shared_service.proc.pid
    before = rss_kib(pid)
    with connect(shared_service.url) as s:
        s.sendall(request_head("POST", "/v1/zones/big/telemetry", {**AUTH, "Content-Length": str(50 * MB)}))
        t0 = time.monotonic()
        status, headers, body = read_response(s)  # answered before a byte of the body was sent
        assert time.monotonic() - t0 < 2.0
        try:  # the server closed the connection: the body is never read
            for _ in range(50):
                s.sendall(b"x" * MB)
        except OSError:
            pass
    assert status == 413 and headers.get("connection") == "close"
    assert b'"too_large"' in body and b"DCOPILOT_MAX_BODY_BYTES" in body
    assert (rss_kib(pid) - before) < 50 * 1024


def test_large_chunked_body_is_refused_while_streaming(shared_service) -> None:
    pid = shared_service.proc.pid
    before = rss_kib(pid)
    chunk = b"x" * MB
    framed = f"{len(chunk):x}\r\n".encode() + chunk + b"\r\n"
    answer: list = []
    with connect(shared_service.url) as s:
        s.sendall(request_head("POST", "/v1/zones/big/telemetry", {**AUTH, "Transfer-Encoding": "chunked"}))
        reader = threading.Thread(target=lambda: answer.append(read_response(s, 20.0)))
        reader.start()
        sent = 0
        try:
            while sent < 50 and reader.is_alive():
                s.sendall(framed)
                sent += 1
        except OSError:
            pass
        reader.join(20)
    assert answer, "no response to a 50 MB chunked body"
    status, _, body = answer[0]
    assert status == 413 and b"too_large" in body
    assert sent < 50, "the server read the whole body"
    assert (rss_kib(pid) - before) < 50 * 1024


@pytest.mark.parametrize(
    ("headers", "message"),
    [({}, b"Missing API key"), ({"X-API-Key": "not-a-real-key-0123456789"}, b"unknown or revoked")],
)
def test_unauthenticated_write_is_refused_before_the_body(shared_service, headers, message) -> None:
    with connect(shared_service.url) as s:  # announce 1 MB and send none of it: no wait for the body
        s.sendall(request_head("POST", "/v1/zones/z/actions", {**headers, "Content-Length": str(MB)}))
        status, h, body = read_response(s, 5.0)
    assert status == 401 and message in body and h.get("www-authenticate") == "Bearer"


@pytest.mark.parametrize(
    "body",
    [b'{"timestamp": 1.7e9, "observation": {"\xa5": 1}}', b"[" * 100_000 + b"]" * 100_000],
    ids=["not_utf8", "nested_100k"],
)
def test_unparseable_json_is_422_invalid_request(shared_service, body) -> None:
    with shared_service.client("admin") as c:
        make_zone(c, "guard-json")
        r = c.post("/v1/zones/guard-json/actions", content=body, headers={"content-type": "application/json"})
        assert r.status_code == 422, r.text
        assert r.json()["error"]["code"] == "invalid_request"
        assert "not valid JSON" in r.json()["error"]["message"]
        assert c.get("/healthz").status_code == 200  # same client, connection still fine


@pytest.mark.parametrize(
    ("method", "path", "field"),
    [
        ("GET", "/v1/specs/9223372036854775808", "spec_id"),
        ("GET", "/v1/zones/guard-json/specs?before=9223372036854775808", "before"),
        ("GET", "/v1/zones/guard-json/history?after=9223372036854775808", "after"),
        ("POST", "/v1/zones/guard-json/specs/9223372036854775808/rollback", "revision"),
    ],
)
def test_ids_past_64_bits_are_422_naming_the_field(shared_service, method, path, field) -> None:
    with shared_service.client("admin") as c:
        make_zone(c, "guard-json")
        r = c.request(method, path, json={"reason": "overflow probe"} if method == "POST" else None)
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err == {
        "code": "invalid_request",
        "field": field,
        "message": err["message"],
        "errors": [{"code": "less_than_equal", "field": field, "message": err["message"]}],
    }
    assert "9223372036854775807" in err["message"]


def test_env_key_audit_actor_is_the_name_never_the_secret(shared_service) -> None:
    with shared_service.client("operator") as c:
        zone = make_zone(c, "guard-actor")
        specs = c.get("/v1/zones/guard-actor/specs").json()["specs"]
    assert zone["created_by"] == "env:operator"
    assert {s["actor"] for s in specs} == {"env:operator"}
    secret = KEYS["operator"]
    assert all(secret[:4] not in s["actor"] for s in specs)


def test_env_keys_need_a_name() -> None:
    from pydantic import ValidationError

    from service.settings import Settings

    with pytest.raises(ValidationError, match="no name"):
        Settings(api_keys="operator:op-test-key-0123456789")
    assert Settings(api_keys="operator:alice:op-test-key-0123456789").env_keys == [
        ("operator", "alice", "op-test-key-0123456789")
    ]


def test_unexpected_error_is_500_and_the_connection_stays_usable(tmp_path, models_dir) -> None:
    """An in-process uvicorn with one route that fails: the 500 is the documented JSON and the same
    keep-alive connection serves the next request."""
    import uvicorn
    from conftest import free_port

    from service.app import create_app
    from service.settings import Settings

    settings = Settings(
        database_url=f"sqlite:///{tmp_path / 'r.db'}", models_dir=models_dir, auth_disabled=True
    )
    app = create_app(settings)

    @app.get("/boom")
    def boom() -> None:
        raise RuntimeError("a bug")

    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="critical"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 20
        while not server.started and time.monotonic() < deadline:
            time.sleep(0.05)
        with connect(f"http://127.0.0.1:{port}") as s:
            s.sendall(request_head("GET", "/boom", {}))
            status, headers, body = read_response(s)
            assert status == 500 and b'"internal_error"' in body
            assert headers.get("connection") != "close"
            s.sendall(request_head("GET", "/healthz", {}))
            status2, _, body2 = read_response(s)
        assert status2 == 200 and b"ok" in body2
    finally:
        server.should_exit = True
        thread.join(10)
