"""Security headers over HTTP on each route class: data and errors are never cached and never sniffed; the
console and Swagger pages (and the packaged index.html opened directly) carry a CSP and may not be framed;
Swagger does not keep the key in localStorage."""

from __future__ import annotations

import time

import pytest
from svc_testlib import make_zone, obs_a

from service.console.routes import CONSOLE_CSP, DOCS_CSP


@pytest.fixture(scope="module")
def svc(shared_service):
    make_zone(shared_service.client("operator"), "sh")
    return shared_service


def _data_headers(r) -> None:
    assert r.headers["cache-control"] == "no-store", (r.request.url, r.headers)
    assert r.headers["x-content-type-options"] == "nosniff", (r.request.url, r.headers)


def test_data_and_error_responses_are_no_store_and_nosniff(svc):
    viewer, ic = svc.client("viewer"), svc.client("integrator")
    for r in (
        viewer.get("/v1/zones"),
        viewer.get("/v1/zones/sh/specs"),
        ic.post("/v1/zones/sh/actions", json={"timestamp": time.time(), "observation": obs_a()}),
        ic.post(
            "/v1/actions/batch",
            json={"steps": [{"zone_id": "sh", "timestamp": time.time(), "observation": obs_a()}]},
        ),
        svc.client(None).get("/healthz"),
        svc.client(None).get("/readyz"),
        svc.client(None).get("/metrics"),
        svc.client(None).get("/openapi.json"),
        svc.client(None).post("/v1/zones/sh/actions", json={}),  # 401 from the request guard
        viewer.get("/v1/zones/nosuch"),  # 404 from the domain
        viewer.get("/no/such/route"),  # 404 from routing
        ic.post("/v1/zones/sh/actions", json={"timestamp": "x"}),  # 422
    ):
        assert r.status_code in (200, 401, 404, 422), r.text
        _data_headers(r)


@pytest.mark.parametrize(
    ("path", "csp"),
    [("/console", CONSOLE_CSP), ("/console/static/index.html", CONSOLE_CSP), ("/docs", DOCS_CSP)],
)
def test_pages_carry_their_csp_and_refuse_framing(svc, path, csp):
    r = svc.client(None).get(path)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert r.headers["content-security-policy"] == csp
    assert "frame-ancestors 'none'" in csp and "script-src 'self';" in csp and "unsafe" not in csp
    assert r.headers["x-frame-options"] == "DENY" and r.headers["x-content-type-options"] == "nosniff"
    assert r.headers["cache-control"] == "no-cache" and r.headers["referrer-policy"] == "no-referrer"


def test_packaged_assets_and_the_swagger_page(svc):
    anon = svc.client(None)
    js = anon.get("/console/static/console.js")
    assert js.headers["x-content-type-options"] == "nosniff" and js.headers["cache-control"] == "no-cache"
    html = anon.get("/docs").text
    assert "<script>" not in html  # no inline script: the CSP allows files from the service only
    init = anon.get("/console/static/swagger-init.js").text
    assert "persistAuthorization: false" in init and "validatorUrl: null" in init
