"""A real Prometheus (Debian's `prometheus`) scrapes the service while the demo's emulator runs a short
scenario; its query API must return the violation, latency and revision metrics with the expected values."""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from pathlib import Path

import httpx
import pytest
import yaml

from plant.bms.client import ServiceClient
from plant.bms.emulator import Emulator
from plant.bms.scenario import load_scenario
from plant.bms.service_process import ServiceProcess, free_port

ROOT = Path(__file__).resolve().parents[2]
PROMETHEUS = shutil.which("prometheus")
PROMTOOL = shutil.which("promtool")  # shipped in the same Debian package
KEYS = {"operator": "prom-test-operator-key-123", "integrator": "prom-test-integrator-key-123"}

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        PROMETHEUS is None, reason="prometheus is not installed (scripts/install_prometheus.sh)"
    ),
]


def _models(tmp: Path) -> Path:
    """The committed family-a artefact, or an untrained test artefact when it has not been built yet."""
    if (ROOT / "models" / "a" / "manifest.json").is_file():
        return ROOT / "models"
    from artefact_fixtures import make_test_artefact

    from plant.spec import get_family

    make_test_artefact(tmp / "models" / "a", get_family("a").as_dict(), seed=1, hidden=(32, 32), hyper_hidden=(64, 64),
                       mu_estimator={"kind": "linear_power", "idle_kw_per_unit": 0.5, "peak_kw_per_unit": 1.0})  # fmt: skip
    return tmp / "models"


def _query(prom: str, expr: str) -> list[dict]:
    r = httpx.get(f"{prom}/api/v1/query", params={"query": expr}, timeout=5)
    r.raise_for_status()
    body = r.json()
    assert body["status"] == "success", body
    return body["data"]["result"]


def _value(prom: str, expr: str) -> float | None:
    res = _query(prom, expr)
    return float(res[0]["value"][1]) if res else None


def _dashboard_queries_answer(prom: str) -> None:
    """Every Grafana panel query parses in Prometheus; the core panels have data after a run."""
    dash = json.loads((ROOT / "docker" / "grafana" / "dashboards" / "dcopilot.json").read_text())
    empty = []
    for panel in dash["panels"]:
        for target in panel["targets"]:
            expr = target["expr"].replace("$zone", ".*").replace("$__range", "1h")
            if not _query(prom, expr):  # _query asserts status == success: the expression parsed
                empty.append(panel["title"])
    # these need a humidity family, water meters or an HTTP error: every other panel must answer
    allowed_empty = {
        "Humidity SLA violation (last step)",
        "WUE",
        "HTTP errors (per second)",
    }
    assert set(empty) <= allowed_empty, empty


def _promtool_clean(exposition: str) -> None:
    """`promtool check metrics` must print nothing and exit 0 on this exposition text."""
    assert PROMTOOL is not None, "promtool is missing although prometheus is installed"
    assert "dcopilot_actions_total" in exposition
    out = subprocess.run(
        [PROMTOOL, "check", "metrics"], input=exposition, capture_output=True, text=True, timeout=30
    )
    assert out.returncode == 0 and not (out.stdout + out.stderr).strip(), out.stdout + out.stderr


def test_prometheus_scrapes_demo_metrics(tmp_path: Path) -> None:
    env = {
        "DCOPILOT_DATABASE_URL": f"sqlite:///{tmp_path / 'dcopilot.db'}",
        "DCOPILOT_MODELS_DIR": str(_models(tmp_path)),
        "DCOPILOT_API_KEYS": ",".join(f"{r}:{r}:{k}" for r, k in KEYS.items()),
        "DCOPILOT_ACCESS_LOG": "false",
        "DCOPILOT_STALENESS_CLOCK": "zone",
    }
    with ServiceProcess(env, tmp_path / "service.log") as svc:
        # the shipped scrape config, pointed at this service and scraping every second
        cfg = yaml.safe_load((ROOT / "docker" / "prometheus" / "prometheus.yml").read_text())
        cfg["global"]["scrape_interval"] = "1s"
        cfg["scrape_configs"][0]["static_configs"][0]["targets"] = [f"127.0.0.1:{svc.port}"]
        cfg["rule_files"] = [str(ROOT / "docker" / "prometheus" / rf) for rf in cfg["rule_files"]]
        (tmp_path / "prometheus.yml").write_text(yaml.safe_dump(cfg))
        port = free_port()
        prom_url = f"http://127.0.0.1:{port}"
        proc = subprocess.Popen(
            [PROMETHEUS, f"--config.file={tmp_path / 'prometheus.yml'}", f"--storage.tsdb.path={tmp_path / 'tsdb'}",
             f"--web.listen-address=127.0.0.1:{port}"],
            stdout=(tmp_path / "prometheus.log").open("wb"), stderr=subprocess.STDOUT,
        )  # fmt: skip
        try:
            deadline = time.monotonic() + 30
            while True:
                try:
                    if httpx.get(f"{prom_url}/-/ready", timeout=1).status_code == 200:
                        break
                except httpx.TransportError:
                    pass
                assert time.monotonic() < deadline, (tmp_path / "prometheus.log").read_text()[-2000:]
                time.sleep(0.2)
            client = ServiceClient(svc.url, KEYS["operator"], KEYS["integrator"])
            res = Emulator(load_scenario("smoke"), client).run()
            client.close()
            steps = len(res.rows)
            last = res.rows[-1]
            expected_revisions = 2  # commissioning + the SLA change (operator)
            # wait for a scrape that saw the whole run
            deadline = time.monotonic() + 30
            while (_value(prom_url, "sum(dcopilot_actions_total)") or 0) < steps:
                assert time.monotonic() < deadline, "Prometheus never saw every action"
                time.sleep(0.5)
            # and one scrape more: a rate needs two samples, and a fast run can fit between two scrapes
            while (_value(prom_url, "min(count_over_time(dcopilot_actions_total[5m]))") or 0) < 2:
                assert time.monotonic() < deadline, "Prometheus never scraped the counters twice"
                time.sleep(0.5)
            up = _value(prom_url, f'up{{job="dcopilot",instance="127.0.0.1:{svc.port}"}}')
            assert up == 1.0
            assert (
                _value(prom_url, 'sum(dcopilot_spec_revisions_total{source="operator"})')
                == expected_revisions
            )
            telemetry_revs = _value(prom_url, 'sum(dcopilot_spec_revisions_total{source="telemetry"})')
            assert telemetry_revs is not None and telemetry_revs >= 1  # the server installation was noticed
            assert _value(prom_url, "sum(dcopilot_action_compute_seconds_count)") == steps
            gen = _value(prom_url, "sum(dcopilot_policy_generation_seconds_count)")
            assert gen is not None and gen >= expected_revisions + telemetry_revs
            p99 = _value(
                prom_url, "histogram_quantile(0.99, sum by (le) (dcopilot_action_compute_seconds_bucket))"
            )
            assert p99 is not None and 0 < p99 < 0.05
            band = _value(
                prom_url, 'dcopilot_zone_sla_band{zone="hall1-zone1",kind="temperature",edge="high"}'
            )
            assert band == last["band_high"]  # 23 C after the SLA change, band +-1
            reading = _value(prom_url, 'dcopilot_zone_reading{zone="hall1-zone1",kind="temperature"}')
            assert reading == pytest.approx(
                res.rows[-2]["zone_air_temperature"], abs=1e-9
            )  # the last observation
            violation = _value(prom_url, 'dcopilot_zone_violation{zone="hall1-zone1",kind="temperature"}')
            assert violation == pytest.approx(last["service_temperature_violation"], abs=1e-9)
            accumulated = _value(
                prom_url, 'dcopilot_zone_violation_seconds_total{zone="hall1-zone1",kind="temperature"}'
            )
            expected_cs = 900.0 * sum(r["service_temperature_violation"] or 0.0 for r in res.rows)
            assert accumulated == pytest.approx(expected_cs, rel=1e-6, abs=1e-9)
            # the process and Python collectors are exported
            assert (
                _value(prom_url, f'process_start_time_seconds{{instance="127.0.0.1:{svc.port}"}}') or 0
            ) > 0
            assert _query(prom_url, "python_info")
            # the last-step age of the zone that just ran is fresh; the shipped alert rules are loaded
            age = _value(prom_url, 'min by (zone) (dcopilot_zone_last_step_age_seconds{zone="hall1-zone1"})')
            assert age is not None and 0 <= age < 60
            rules = httpx.get(f"{prom_url}/api/v1/rules", timeout=5).json()["data"]["groups"]
            loaded = {r["name"]: r["health"] for g in rules for r in g["rules"]}
            assert loaded == {"DCoPilotZoneSilent": "ok", "DCoPilotServiceDown": "ok"}, loaded
            _dashboard_queries_answer(prom_url)
            # the live exposition after a whole run passes Prometheus's own linter
            _promtool_clean(httpx.get(f"{svc.url}/metrics", timeout=5).text)
        finally:
            proc.terminate()
            proc.wait(timeout=10)
