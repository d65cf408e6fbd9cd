"""The shipped Prometheus alert rules: valid (`promtool check rules`), loaded by the shipped scrape
config and mounted by docker-compose, and firing as their unit test says (`promtool test rules`)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
RULES = ROOT / "docker" / "prometheus" / "alerts.yml"
UNIT_TEST = Path(__file__).resolve().parent / "alerts_test.yml"
PROMTOOL = shutil.which("promtool")
need_promtool = pytest.mark.skipif(
    PROMTOOL is None, reason="promtool is not installed (scripts/install_prometheus.sh)"
)


def _promtool(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    assert PROMTOOL is not None
    return subprocess.run([PROMTOOL, *args], cwd=cwd, capture_output=True, text=True, timeout=60)


def test_rules_are_referenced_by_the_scrape_config_and_mounted_by_compose() -> None:
    prom = yaml.safe_load((ROOT / "docker" / "prometheus" / "prometheus.yml").read_text())
    assert prom["rule_files"] == ["alerts.yml"]
    compose = yaml.safe_load((ROOT / "docker" / "docker-compose.yml").read_text())
    volumes = compose["services"]["prometheus"]["volumes"]
    assert "./prometheus/alerts.yml:/etc/prometheus/alerts.yml:ro" in volumes
    names = [r["alert"] for g in yaml.safe_load(RULES.read_text())["groups"] for r in g["rules"]]
    assert names == ["DCoPilotZoneSilent", "DCoPilotServiceDown"]
    # the silent-zone rule compares against the service's own setting, exported by service/metrics.py
    metrics_src = (ROOT / "service" / "metrics.py").read_text()
    for name in ("dcopilot_zone_last_step_age_seconds", "dcopilot_stale_after_seconds"):
        assert f'"{name}"' in metrics_src and name in RULES.read_text()


@need_promtool
def test_promtool_checks_the_rules() -> None:
    out = _promtool("check", "rules", str(RULES), cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "SUCCESS: 2 rules found" in out.stdout


@need_promtool
def test_promtool_unit_test_fires_on_a_silent_zone_only(tmp_path: Path) -> None:
    out = _promtool("test", "rules", UNIT_TEST.name, cwd=UNIT_TEST.parent)
    assert out.returncode == 0, out.stdout + out.stderr
    # the unit test can fail: with `for: 5m` the 34th minute has no alert yet
    rules = tmp_path / "alerts.yml"
    rules.write_text(RULES.read_text().replace("for: 2m", "for: 5m"))
    test = yaml.safe_load(UNIT_TEST.read_text())
    test["rule_files"] = [str(rules)]
    (tmp_path / "alerts_test.yml").write_text(yaml.safe_dump(test))
    out = _promtool("test", "rules", "alerts_test.yml", cwd=tmp_path)
    assert out.returncode != 0 and "DCoPilotZoneSilent" in out.stdout + out.stderr
