"""The operator console and Swagger UI in a real headless Chromium (Debian's, driven by playwright).

A live service gets one day of recorded steps; the browser signs in, finds the zone, reads the chart back
(every drawn sample against what was served), posts an SLA through its preview, rolls back, and meets the
service's 403 as a viewer. Swagger /docs must render with every request answered by the service itself.
"""

from __future__ import annotations

import math
import os
import shutil
import time
from collections.abc import Iterator

import pytest
from conftest import KEYS
from svc_testlib import make_zone, obs_a

pytestmark = pytest.mark.slow  # a browser and a service: ~10 s on an idle 2-core machine, < 60 s loaded

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
T0 = 1_750_000_500.0  # a replayed day (the service measures staleness on the zone's clock)
STEPS = 96


def _need_browser() -> None:
    if not os.path.exists(CHROMIUM):
        msg = f"no Chromium at {CHROMIUM}: run scripts/install_chromium.sh (Debian's chromium package)"
        if os.environ.get("CI"):
            pytest.fail("CI must install Chromium for the console test; " + msg)
        pytest.skip(msg)
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        if os.environ.get("CI"):
            pytest.fail("playwright is missing (dev extra)")
        pytest.skip("playwright is not installed (pip install -e '.[dev]')")


@pytest.fixture(scope="module")
def browser() -> Iterator:
    _need_browser()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"])
        yield b
        b.close()


FAULTY = 70  # a faulty sensor: 60 C, outside the plausible range (served by the fallback, still recorded)


def _temperature(i: int) -> float:
    """In band (24 +- 1) with a slow swing, a 1-hour excursion to 25.9 C that trips the fallback, and one
    implausible reading."""
    if i == FAULTY:
        return 60.0
    return 25.9 if 40 <= i < 44 else round(24.0 + 0.6 * math.sin(i / 96 * 2 * math.pi), 3)


@pytest.fixture(scope="module")
def live(tmp_path_factory, models_dir):
    from conftest import ServiceProcess

    d = tmp_path_factory.mktemp("console")
    svc = ServiceProcess(
        f"sqlite:///{d / 'registry.db'}",
        models_dir,
        d / "service.log",
        DCOPILOT_STALENESS_CLOCK="zone",
        # the excursion's first step (the policy's step before it failed: 1 of ~40 judged, > 2 %) distrusts the
        # policy once 40 steps are served; the probation a week later (after the test's steps)
        DCOPILOT_DISTRUST_SHARE="0.02",
        DCOPILOT_DISTRUST_MIN_STEPS="40",
        DCOPILOT_DISTRUST_PROBATION_AFTER_S=str(7 * 86400),
    ).start()
    make_zone(svc.client("operator"), "hall-a1")
    ic = svc.client("integrator")
    served = []
    for i in range(STEPS):
        body = {"timestamp": T0 + 900 * i, "observation": obs_a(zone_air_temperature=_temperature(i))}
        if i == FAULTY:
            body["on_invalid"] = "fallback"
        r = ic.post("/v1/zones/hall-a1/actions", json=body)
        assert r.status_code == 200, r.text
        served.append(r.json())
    # telemetry of a plant of exactly the active 120 units (no regeneration): the zone gets a mu vector
    samples = [{"timestamp": T0 + 900 * i, "it_power": 120 * (0.5 + 0.5 * (0.4 + 0.04 * i)),
                "workload_utilisation": 0.4 + 0.04 * i,
                "extra": {"zone_air_temperature": _temperature(i), "supply_air_temperature": 18.0,
                          "outdoor_dry_bulb": 25.0}} for i in range(12)]  # fmt: skip
    r = ic.post("/v1/zones/hall-a1/telemetry", json={"samples": samples})
    assert r.status_code == 200 and not r.json()["regenerated"], r.text
    viewer = svc.client("viewer")
    for _ in range(100):  # step records are written in batches
        if len(viewer.get("/v1/zones/hall-a1/history").json()["steps"]) == STEPS:
            break
        time.sleep(0.05)
    _silent_zone(svc, f"sqlite:///{d / 'registry.db'}")
    yield svc, served
    svc.stop()


SILENT_DAYS = 152  # hall-a2's BMS went silent five months ago


def _silent_zone(svc, url: str) -> None:
    """Zone hall-a2, in band at its last step, which reached the service 152 days ago (the step record is
    written as the recorder would have written it then)."""
    from sqlalchemy import create_engine
    from sqlalchemy.orm import Session

    from service.db.models import ActionStep

    make_zone(svc.client("operator"), "hall-a2")
    then = time.time() - SILENT_DAYS * 86400
    engine = create_engine(url)
    with Session(engine) as s:
        s.add(ActionStep(zone_id="hall-a2", t=then, received_at=then, spec_id=None, policy_id=None, mode="policy",
                         reasons="", temperature_violation=0.0, humidity_violation=None,
                         observation=obs_a(), action={"supply_air_temperature_setpoint": 18.0}, compute_us=50.0,
                         meters=None, valid_until=then + 1800, overrides=""))  # fmt: skip
        s.commit()
    engine.dispose()


def _num(v: float) -> str:
    """The console's number format (Math.round(v * 100) / 100, then JavaScript's String)."""
    r = math.floor(v * 100 + 0.5) / 100
    return str(int(r)) if r == int(r) else repr(r)


def _sign_in(page, url: str, role: str) -> None:
    page.goto(url + "/console")
    page.fill("#key", KEYS[role])
    page.click("#signin-form button")
    page.wait_for_selector(f"#who:has-text('({role})')")


def test_console_sign_in_zone_chart_post_with_preview_and_rollback(browser, live):
    svc, served = live
    page = browser.new_page(viewport={"width": 1400, "height": 1200})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: m.type == "error" and errors.append(m.text))  # CSP violations land here
    response = page.goto(svc.url + "/console")
    assert "default-src 'self'" in response.headers["content-security-policy"]  # nothing from elsewhere
    _sign_in(page, svc.url, "operator")
    assert page.evaluate("sessionStorage.getItem('dcopilot.apiKey')") == KEYS["operator"]
    assert not page.is_visible("#readonly-note")

    # the zone list: active SLA and the controller of the last step
    row = page.locator("#zones tr[data-zone='hall-a1']")
    row.wait_for()
    assert row.locator("td.psi").inner_text() == "temperature 24 C (r1)"
    assert row.locator("td.mode").inner_text() == served[-1]["mode"]

    # the chart: every sample drawn is a served step, the controller strip matches the modes served
    row.click()
    page.wait_for_selector("svg[data-panel='temperature'] .series-value circle.pt")
    pts = page.eval_on_selector_all(
        "svg[data-panel='temperature'] .series-value .pt", "els => els.map(e => [+e.dataset.t, +e.dataset.v])"
    )
    assert pts == [[T0 + 900 * i, _temperature(i)] for i in range(STEPS)]
    outside = page.eval_on_selector_all(
        "svg[data-panel='temperature'] .pt.outside", "els => els.map(e => +e.dataset.v)"
    )
    assert outside == [25.9] * 4  # drawn as outside the 23-25 C band
    # the implausible reading is an off-scale marker; it does not stretch the axis
    offscale = page.eval_on_selector_all(
        "svg[data-panel='temperature'] .pt.offscale", "els => els.map(e => [+e.dataset.t, +e.dataset.v])"
    )
    assert offscale == [[T0 + 900 * FAULTY, 60.0]] and served[FAULTY]["mode"] == "fallback"
    ticks = page.eval_on_selector_all(
        "svg[data-panel='temperature'] .axis text", "els => els.map(e => e.textContent)"
    )
    assert max(float(t) for t in ticks if t.replace(".", "").isdigit()) < 30
    strip = page.eval_on_selector_all(
        "svg[data-panel='temperature'] .series-controller rect",
        "els => els.map(e => [e.dataset.mode, +e.dataset.steps, +e.dataset.from])",
    )
    modes = [s["mode"] for s in served]
    n_fallback = modes.count("fallback")
    assert 4 <= n_fallback < STEPS and sum(n for m, n, _ in strip if m == "fallback") == n_fallback
    assert sum(n for _, n, _ in strip) == STEPS
    assert next(f for m, _, f in strip if m == "fallback") == T0 + 900 * modes.index("fallback")
    setpoints = page.eval_on_selector_all(
        "svg[data-panel='temperature'] .series-setpoint .sp", "els => els.map(e => +e.dataset.v)"
    )
    assert setpoints == pytest.approx([s["setpoints"]["supply_air_temperature_setpoint"] for s in served])
    assert page.locator("svg[data-panel='temperature'] .series-band polygon").count() == 1
    summary = page.inner_text("#chart-summary")
    assert f"{STEPS} steps" in summary and f"fallback on {n_fallback} " in summary
    assert "outside the band on 4 steps (worst 0.9 C" in summary

    # the identified plant: each parameter with its error and status, the reason as the tooltip
    design = page.locator("#zone-facts [data-mu='it_design_load']")
    assert design.inner_text().startswith("it_design_load: 120 ± ") and "kW" in design.inner_text()
    airflow = page.locator("#zone-facts [data-mu='airflow_per_it_kw']")
    assert airflow.inner_text() == "airflow_per_it_kw: — kg/s/kW not identifiable"
    # samples 1-11 found the airflow served before them (sample 0 has no step before it): 10 intervals, 3
    # of them with the storage FIR's 7 before them
    assert airflow.get_attribute("title").startswith("3 heat-balance intervals with 7 before them (need 24;")

    # the excursion made the safety layer distrust the policy: shown, and an operator re-enables it here
    assert row.locator("td.trust").inner_text() == "distrusted"
    facts = page.inner_text("#zone-facts").lower()
    assert "distrusted since" in facts and "retries on probation at" in facts
    page.fill("#trust-reason", "browser test: excursion explained (door left open)")
    page.click("#trust-form button")
    page.wait_for_selector("#banner.info:has-text('trusted again')")
    trust = svc.client("viewer").get("/v1/zones/hall-a1/policy-trust").json()
    assert trust["state"] == "trusted" and trust["last_event"]["event"] == "re_enabled"
    assert (
        trust["last_event"]["actor"] == "env:operator" and "door left open" in trust["last_event"]["reason"]
    )
    page.wait_for_selector("#zones tr[data-zone='hall-a1'] td.trust:has-text('trusted')")
    assert not page.is_visible("#trust-box")

    # post an SLA: Activate stays disabled until a preview of exactly this form
    page.fill("#psi-fields input[name='temperature_setpoint']", "25.5")
    assert page.is_disabled("#activate-btn")
    page.click("#preview-btn")
    page.wait_for_selector("#preview.accepted")
    assert "Inside the trained envelope" in page.inner_text("#preview h3")
    change = page.locator("#preview tr[data-change='temperature_setpoint'] td").all_inner_texts()
    assert change == ["temperature_setpoint (C)", "24", "25.5", "+1.5"]
    # the policies' setpoints at the last recorded step, as the service computed them
    api = svc.client("operator").post(
        "/v1/zones/hall-a1/specs/preview", json={"psi": {"temperature_setpoint": 25.5}}
    )
    out = api.json()["policy_output"]
    assert out["t"] == T0 + 900 * (STEPS - 1)
    for name, proposed in out["proposed"].items():
        cells = page.locator(f"#preview tr[data-action='{name}'] td").all_inner_texts()
        assert cells[1:3] == [_num(out["active"][name]), _num(proposed)], (name, cells)
    # an empty reason is refused in place: the message next to the field, nothing sent
    page.click("#activate-btn")
    page.wait_for_selector("#reason-error:has-text('A reason is required')")
    assert page.evaluate("document.activeElement.id") == "reason"
    assert not page.is_visible("#banner:not(.info)")  # no request, no 422 far away
    assert len(svc.client("viewer").get("/v1/zones/hall-a1/specs").json()["specs"]) == 1
    page.fill("#reason", "browser test: warmer for the efficiency campaign")
    assert not page.is_visible("#reason-error")
    page.click("#activate-btn")
    page.wait_for_selector("#banner.info:has-text('Revision r2 is active')")
    page.wait_for_selector("#revisions tr.active[data-revision='2']")
    z = svc.client("viewer").get("/v1/zones/hall-a1").json()["active_spec"]
    assert z["revision"] == 2 and z["psi"] == {"temperature_setpoint": 25.5}
    assert z["reason"] == "browser test: warmer for the efficiency campaign" and z["actor"] == "env:operator"

    # a refused preview: the envelope is named and nothing can be activated
    page.fill("#psi-fields input[name='temperature_setpoint']", "30")
    page.click("#preview-btn")
    page.wait_for_selector("#preview.refused")
    assert "[22, 27]" in page.inner_text("#preview") and page.is_disabled("#activate-btn")

    # roll back to r1: a new revision r3 that says so
    # the preview first: what r1 would re-activate against the active r2, and mu against the estimate
    page.click("#revisions tr[data-revision='1'] button.rollback")
    cells = page.locator("#rollback-preview tr[data-change='temperature_setpoint'] td")
    cells.first.wait_for()
    assert cells.all_inner_texts() == ["temperature_setpoint (C)", "25.5", "24"]
    api = svc.client("operator").post("/v1/zones/hall-a1/specs/1/rollback/preview").json()
    assert api["accepted"] and api["active_revision"] == 2
    if api["mu_estimate"] is not None:
        est = page.inner_text("#rollback-preview .mu-vs-estimate")
        assert f"restores {_num(api['mu_estimate']['rollback'])}" in est
        assert f"estimate is {_num(api['mu_estimate']['estimate'])}" in est
    # an empty reason is refused in place, nothing sent
    page.click("#rollback-confirm")
    page.wait_for_selector("#rollback-reason-error:has-text('A reason is required')")
    assert len(svc.client("viewer").get("/v1/zones/hall-a1/specs").json()["specs"]) == 2
    page.fill("#rollback-reason", "browser test: back to commissioning")
    page.click("#rollback-confirm")
    page.wait_for_selector("#banner.info:has-text('r3 re-activates r1')")
    page.wait_for_selector("#revisions tr.active[data-revision='3']:has-text('rollback of r1')")
    z = svc.client("viewer").get("/v1/zones/hall-a1").json()["active_spec"]
    assert (z["revision"], z["rollback_of"], z["psi"]) == (3, 1, {"temperature_setpoint": 24.0})
    assert errors == []
    page.close()


def test_console_viewer_sees_the_services_403(browser, live):
    svc, _ = live
    page = browser.new_page(viewport={"width": 1400, "height": 1200})
    _sign_in(page, svc.url, "viewer")
    page.click("#zones tr[data-zone='hall-a1']")
    page.wait_for_selector("svg[data-panel='temperature']")
    assert "need an operator key" in page.inner_text("#readonly-note")
    page.fill("#psi-fields input[name='temperature_setpoint']", "25")
    page.click("#preview-btn")
    page.wait_for_selector("#banner:not(.info):has-text('403 forbidden')")
    assert "viewer" in page.inner_text("#banner") and page.is_disabled("#activate-btn")
    before = len(svc.client("viewer").get("/v1/zones/hall-a1/specs").json()["specs"])
    page.locator("#revisions button.rollback").first.click()
    page.fill("#rollback-reason", "not allowed")
    page.click("#rollback-confirm")
    page.wait_for_selector("#banner:has-text('403 forbidden')")
    assert len(svc.client("viewer").get("/v1/zones/hall-a1/specs").json()["specs"]) == before
    # a wrong key is refused at sign-in with the service's message
    page.click("#signout")
    page.fill("#key", "not-a-key-0123456789")
    page.click("#signin-form button")
    page.wait_for_selector("#banner:has-text('401 unauthorized')")
    assert page.is_visible("#signin") and page.evaluate("sessionStorage.getItem('dcopilot.apiKey')") is None
    page.close()


def test_swagger_ui_renders_offline(browser, live):
    svc, _ = live
    context = browser.new_context()
    foreign: list[str] = []

    def only_the_service(route) -> None:
        if route.request.url.startswith(svc.url):
            route.continue_()
        else:
            foreign.append(route.request.url)
            route.abort()

    context.route("**/*", only_the_service)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: m.type == "error" and errors.append(m.text))  # CSP violations land here
    response = page.goto(svc.url + "/docs")
    assert "script-src 'self';" in response.headers["content-security-policy"]
    assert response.headers["x-frame-options"] == "DENY"
    page.wait_for_selector(".swagger-ui .info .title")
    assert "DCoPilot service" in page.inner_text(".swagger-ui .info .title")
    page.wait_for_selector(".opblock-summary-path[data-path='/v1/zones/{zone_id}/specs/preview']")
    assert page.locator(".opblock").count() >= 20
    # an operation expands (its schema and example render under the CSP)
    page.click(".opblock-summary-path[data-path='/v1/zones/{zone_id}/specs/preview']")
    page.wait_for_selector(".opblock.is-open .opblock-section-request-body")
    # the key given to Authorize stays in memory: nothing in localStorage
    page.click(".btn.authorize")
    page.fill(".modal-ux input[type='text'], .modal-ux input[type='password']", "op-test-key-0123456789")
    page.locator(".modal-ux .auth-btn-wrapper .authorize").first.click()
    page.wait_for_selector(".modal-ux .auth-btn-wrapper button:has-text('Logout')")
    assert page.evaluate("window.ui.getConfigs().persistAuthorization") is False
    assert page.evaluate("Object.keys(localStorage)") == []
    assert foreign == []  # nothing asked of a CDN or any other host
    assert errors == []
    context.close()


def _in_viewport(page, selector: str) -> bool:
    return page.eval_on_selector(
        selector,
        "e => { const r = e.getBoundingClientRect(); return r.height > 0 && r.top >= 0 && "
        "r.bottom <= window.innerHeight + 1 && r.left >= 0 && r.right <= window.innerWidth; }",
    )


def test_console_stale_zone_banner_in_view_fahrenheit_entry_and_legend(browser, live):
    svc, _ = live
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    _sign_in(page, svc.url, "operator")
    # a zone whose last step is 152 days old is stale with its age, never a green "in band"
    row = page.locator("#zones tr[data-zone='hall-a2']")
    row.wait_for()
    sla = row.locator("td.sla").inner_text()
    assert sla == f"stale: no step for {SILENT_DAYS} d" and "in band" not in sla
    assert row.locator("td.sla .badge").get_attribute("class") == "badge bad"
    assert page.locator("#zones tr[data-zone='hall-a1'] td.sla").inner_text() != sla  # fresh: not stale
    row.click()
    page.wait_for_selector("#zone-facts [data-fact='last step received']")
    fact = page.inner_text("#zone-facts [data-fact='last step received']")
    assert f"{SILENT_DAYS} d ago (stale after 30 min)" in fact

    # a 422 far down the page: the banner is where the operator is looking
    page.fill("#psi-fields input[name='temperature_setpoint']", "75")
    page.click("#preview-btn")
    page.wait_for_selector("#banner:not(.info):has-text('422')")
    assert "physically implausible" in page.inner_text("#banner") and "Fahrenheit" in page.inner_text(
        "#banner"
    )
    assert page.evaluate("window.scrollY") > 300  # the form is below the fold: the page was scrolled
    assert _in_viewport(page, "#banner")
    page.click("#banner .dismiss")
    assert not page.is_visible("#banner")

    # the same value in °F: converted by the service, both shown
    page.select_option("select[data-unit-for='temperature_setpoint']", "F")
    assert page.input_value("#psi-fields input[name='temperature_setpoint']") == "167"  # 75 C, kept
    page.fill("#psi-fields input[name='temperature_setpoint']", "77")
    assert page.inner_text("[data-both='temperature_setpoint']") == "= 25 °C"
    assert "(71.6..80.6 °F)" in page.inner_text("#psi-fields")
    page.click("#preview-btn")
    page.wait_for_selector("#preview.accepted")
    cells = page.locator("#preview tr[data-change='temperature_setpoint'] td").all_inner_texts()
    assert cells == ["temperature_setpoint (C)", "24", "25 (77 °F entered)", "+1"]
    assert _in_viewport(page, "#preview h3")
    page.fill("#reason", "browser test: the tenant asked for 77 F")
    page.click("#activate-btn")
    page.wait_for_selector("#banner.info:has-text('Revision r2 is active')")
    active = svc.client("viewer").get("/v1/zones/hall-a2").json()["active_spec"]
    assert active["psi"]["temperature_setpoint"] == pytest.approx(25.0, abs=1e-9)
    # the generation time and the numbers read as numbers
    assert "e-" not in page.inner_text("#banner") and "generated in " in page.inner_text("#banner")

    # the chart's legend names the out-of-band markers and the off-scale marker
    page.click("#zones tr[data-zone='hall-a1']")
    page.wait_for_selector("svg[data-panel='temperature'] .pt.outside")
    legend = page.eval_on_selector_all(
        "svg[data-panel='temperature'] .legend-item",
        "els => els.map(e => [e.dataset.kind, e.textContent, (e.querySelector('.marker') || {}).getAttribute"
        " ? e.querySelector('.marker').getAttribute('fill') : null])",
    )
    marker = page.get_attribute("svg[data-panel='temperature'] .pt.outside", "fill")
    assert ["dot", "outside the band", marker] in legend
    assert ["tri", "off scale (drawn at the edge)", marker] in legend
    boxes = page.eval_on_selector_all(
        "svg[data-panel='temperature'] .legend-item text",
        "els => els.map(e => e.getBBox().x + e.getBBox().width)",
    )
    assert max(boxes) <= 960  # inside the chart (the legend wraps)
    assert errors == []
    page.close()


def _overflow(page) -> dict:
    """Horizontal overflow of the page and of each card, and whether each rollback button is wholly visible."""
    return page.evaluate(
        """() => ({
        page: document.documentElement.scrollWidth - window.innerWidth,
        cards: [...document.querySelectorAll('.card')].filter((c) => c.offsetParent)
                 .map((c) => c.scrollWidth - c.clientWidth),
        buttons: [...document.querySelectorAll('#revisions button.rollback')].map((b) => {
          const r = b.getBoundingClientRect(), card = b.closest('.card').getBoundingClientRect();
          return r.width > 0 && r.left >= card.left && r.right <= card.right && r.right <= window.innerWidth;
        }),
      })"""
    )


def test_console_layout_fits_1400_and_reflows_at_420(browser, live):
    svc, _ = live
    op = svc.client("operator")
    for i, t in enumerate((23.5, 24.5)):  # revisions with long reasons: the history table is at its widest
        r = op.post(
            "/v1/zones/hall-a2/specs",
            json={
                "psi": {"temperature_setpoint": t},
                "reason": (
                    f"layout test {i}: a long operator reason that explains the change in some detail, " * 2
                ),
            },
        )
        assert r.status_code == 201, r.text
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    _sign_in(page, svc.url, "operator")
    page.click("#zones tr[data-zone='hall-a2']")
    page.wait_for_selector("#revisions button.rollback")
    got = _overflow(page)
    assert got["page"] <= 0 and max(got["cards"]) <= 1, got
    assert len(got["buttons"]) >= 2 and all(got["buttons"]), got
    # 420 px (a phone, a narrow side panel): one column, tables as labelled cards, nothing cut off
    page.set_viewport_size({"width": 420, "height": 900})
    page.wait_for_timeout(100)
    got = _overflow(page)
    assert got["page"] <= 0 and max(got["cards"]) <= 1, got
    assert len(got["buttons"]) >= 2 and all(got["buttons"]), got
    lefts = page.eval_on_selector_all(".grid2 > .card", "els => els.map(e => e.getBoundingClientRect().left)")
    assert len(set(lefts)) == 1  # the two form cards are stacked
    assert page.eval_on_selector("#zones tbody tr", "e => getComputedStyle(e).display") == "block"
    label = page.eval_on_selector(
        "#zones tr[data-zone='hall-a2'] td.sla", "e => getComputedStyle(e, '::before').content"
    )
    assert label == '"SLA"'
    page.click("#revisions tr[data-revision='1'] button.rollback")
    assert _in_viewport(page, "#rollback-reason") and _in_viewport(page, "#rollback-confirm")
    page.close()
