"""The control path's front door (:mod:`service.actions.fast_path`) answers exactly as the app's stack does.

Each case is sent once through the app (the front door first) and once straight into the middleware stack
behind it; status, headers (names, values, order) and body must be identical: the successes (a replayed
step: the same answer twice), 401, 403, 404, 409, 413, 422 (single step and batch envelope), a batch with
a bad step, and an unexpected exception's 500. Then: the door really serves the common case without the
stack, and counts it in the HTTP metrics under the route's template.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import orjson
import pytest
from conftest import ENV_KEYS, KEYS
from fastapi.testclient import TestClient
from svc_testlib import obs_a

T0 = 1_800_000_000.0


@pytest.fixture(scope="module")
def app(models_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    from service.app import create_app
    from service.settings import Settings

    db = tmp_path_factory.mktemp("fast-path") / "registry.db"
    settings = Settings(
        database_url=f"sqlite:///{db}",
        models_dir=models_dir,
        api_keys=ENV_KEYS,
        max_body_bytes=4096,
        staleness_clock="zone",
    )
    application = create_app(settings)
    with TestClient(application, headers={"X-API-Key": KEYS["admin"]}) as c:
        spec = {"mu": {"server_units": 120.0}, "psi": {"temperature_setpoint": 24.0}, "reason": "test"}
        for z in ("z1", "z2"):
            c.put(f"/v1/zones/{z}", json={"family": "a", "spec": spec}).raise_for_status()
        yield application


@pytest.fixture(scope="module")
def door(app: Any) -> TestClient:
    return TestClient(app)


@pytest.fixture(scope="module")
def stack(app: Any) -> TestClient:
    """A client of the middleware stack behind the front door (what served every request before it)."""

    async def behind(scope: Any, receive: Any, send: Any) -> None:
        scope["app"] = app
        await app.middleware_stack.app(scope, receive, send)

    return TestClient(behind)


def post(
    c: TestClient, path: str, body: Any, key: str | None = "integrator", raw: bytes | None = None
) -> Any:
    headers = {"content-type": "application/json"}
    if key is not None:
        headers["x-api-key"] = KEYS.get(key, key)
    return c.post(path, content=raw if raw is not None else orjson.dumps(body), headers=headers)


def same(door: TestClient, stack: TestClient, *args: Any, **kw: Any) -> Any:
    a, b = post(stack, *args, **kw), post(door, *args, **kw)
    assert (a.status_code, a.headers.raw, a.content) == (b.status_code, b.headers.raw, b.content)
    return b


def step(t: float, **obs: float | None) -> dict[str, Any]:
    return {"timestamp": t, "observation": obs_a(**obs)}


def test_a_replayed_step_gets_the_same_bytes_and_headers(door: TestClient, stack: TestClient) -> None:
    first = post(door, "/v1/zones/z1/actions", step(T0))
    assert first.status_code == 200, first.text
    r = same(door, stack, "/v1/zones/z1/actions", step(T0))
    assert r.json()["replayed"] is True
    assert r.headers["cache-control"] == "no-store" and r.headers["x-content-type-options"] == "nosniff"


@pytest.mark.parametrize(
    ("key", "status", "code"),
    [
        (None, 401, "unauthorized"),
        ("not-a-key", 401, "unauthorized"),
        ("viewer", 403, "forbidden"),
        ("operator", 403, "forbidden"),
    ],
)
def test_refused_keys(door: TestClient, stack: TestClient, key: str | None, status: int, code: str) -> None:
    r = same(door, stack, "/v1/zones/z1/actions", step(T0 + 900), key=key)
    assert (r.status_code, r.json()["error"]["code"]) == (status, code)
    r = same(door, stack, "/v1/actions/batch", {"steps": [{"zone_id": "z1", **step(T0 + 900)}]}, key=key)
    assert r.status_code == status


def test_unknown_zone_conflict_and_bad_bodies(door: TestClient, stack: TestClient) -> None:
    post(stack, "/v1/zones/nozone/actions", step(T0))  # the route validates the segment once
    r = same(door, stack, "/v1/zones/nozone/actions", step(T0))
    assert (r.status_code, r.json()["error"]["code"]) == (404, "not_found")
    assert post(door, "/v1/zones/z2/actions", step(T0 + 900)).status_code == 200
    r = same(door, stack, "/v1/zones/z2/actions", step(T0 + 900, zone_air_temperature=25.0))
    assert r.status_code == 409
    r = same(door, stack, "/v1/zones/z2/actions", None, raw=b'{"timestamp": 1, "observation": ')
    assert (r.status_code, r.json()["error"]["code"]) == (422, "invalid_request")
    r = same(door, stack, "/v1/zones/z2/actions", {"observation": obs_a()})
    assert (r.status_code, r.json()["error"]["field"]) == (422, "timestamp")
    r = same(door, stack, "/v1/zones/z2/actions", None, raw=b"x" * 5000)
    assert (r.status_code, r.json()["error"]["code"]) == (413, "too_large")
    r = same(door, stack, "/v1/actions/batch", {"steps": []})
    assert (r.status_code, r.json()["error"]["code"]) == (422, "invalid_request")
    r = same(door, stack, "/v1/actions/batch", {"steps": [{"zone_id": "z1", "observation": obs_a()}]})
    assert r.status_code == 200 and r.json()["failed"] == 1


def test_an_unexpected_error_is_the_guards_500(
    app: Any, door: TestClient, stack: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    async def broken(zone_id: str, req: Any) -> Any:
        raise RuntimeError("boom")

    monkeypatch.setattr(app.state.actions, "serve", broken)
    r = same(door, stack, "/v1/zones/z1/actions", step(T0 + 5 * 900))
    assert (r.status_code, r.json()["error"]["code"]) == (500, "internal_error")


def test_the_common_case_skips_the_stack_and_is_counted(
    app: Any, door: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    def count() -> float:
        found = app.state.metrics.registry.get_sample_value(
            "dcopilot_http_requests_total",
            {"route": "/v1/zones/{zone_id}/actions", "method": "POST", "status": "200"},
        )
        return found or 0.0

    before = count()

    async def no_stack(scope: Any, receive: Any, send: Any) -> None:
        raise AssertionError("the stack was used")

    monkeypatch.setattr(app.middleware_stack, "app", no_stack)
    r = post(door, "/v1/zones/z1/actions", step(T0 + 9 * 900))
    assert r.status_code == 200 and "replayed" not in r.json()
    r = post(door, "/v1/actions/batch", {"steps": [{"zone_id": "z2", **step(T0 + 9 * 900)}]})
    assert r.status_code == 200 and r.json()["served"] == 1
    assert count() == before + 1


def test_a_restarted_app_counts_in_its_new_metrics(models_dir: Path, tmp_path: Path) -> None:
    """A second lifespan of the same app object makes new metrics: the door counts there, not in the old."""
    from service.app import create_app
    from service.settings import Settings

    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'r.db'}", models_dir=models_dir,
                              auth_disabled=True, staleness_clock="zone"))  # fmt: skip
    labels = {"route": "/v1/zones/{zone_id}/actions", "method": "POST", "status": "200"}
    spec = {"mu": {"server_units": 120.0}, "psi": {"temperature_setpoint": 24.0}, "reason": "test"}
    for life in range(2):
        with TestClient(app) as c:
            if life == 0:
                c.put("/v1/zones/r1", json={"family": "a", "spec": spec}).raise_for_status()
            for k in range(3):
                assert post(c, "/v1/zones/r1/actions", step(T0 + (10 * life + k) * 900)).status_code == 200
            value = app.state.metrics.registry.get_sample_value("dcopilot_http_requests_total", labels)
            assert value == 3
