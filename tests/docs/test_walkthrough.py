"""Every Markdown walk-through runs verbatim: the shell blocks between the walkthrough markers of each
page that has them are extracted and run with bash against a live service (keys in the environment)."""

from __future__ import annotations

import csv
import io
import os
import re
import secrets
import subprocess
import time
from pathlib import Path

import httpx
import pytest

from plant.bms.service_process import ServiceProcess

ROOT = Path(__file__).resolve().parents[2]
BEGIN, END = "<!-- walkthrough:begin -->", "<!-- walkthrough:end -->"
SHELLS = ("bash", "sh", "shell", "console")
PAGES = [p for p in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))] if BEGIN in p.read_text()]


def walkthrough(text: str, begin: str = BEGIN, end: str = END) -> str:
    """The shell code of the fenced blocks between each `begin` and `end` marker, in order."""
    parts = []
    for section in re.findall(re.escape(begin) + r"(.*?)" + re.escape(end), text, flags=re.S):
        for lang, code in re.findall(r"^```(\w*)\n(.*?)^```", section, flags=re.S | re.M):
            if lang in SHELLS:
                parts.append(code)
    return "\n".join(parts)


def test_the_integration_guide_has_a_walkthrough() -> None:
    assert ROOT / "docs" / "integration.md" in PAGES
    code = walkthrough((ROOT / "docs" / "integration.md").read_text())
    assert "curl" in code and "/actions" in code and "/kpi" in code and "/history" in code


def test_marker_extraction() -> None:
    doc = f"a\n```bash\necho no\n```\n{BEGIN}\n```bash\necho one\n```\ntext\n```json\n{{}}\n```\n{END}\n"
    assert walkthrough(doc) == "echo one\n"


@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_walkthrough_runs_verbatim(page: Path, tmp_path: Path) -> None:
    code = walkthrough(page.read_text())
    assert code.strip(), f"{page.name}: markers without a shell block"
    keys = {role: secrets.token_urlsafe(24) for role in ("operator", "integrator")}
    env = {
        "DCOPILOT_DATABASE_URL": f"sqlite:///{tmp_path / 'walkthrough.db'}",
        "DCOPILOT_MODELS_DIR": str(ROOT / "models"),
        "DCOPILOT_API_KEYS": ",".join(f"{r}:{r}:{k}" for r, k in keys.items()),
        "DCOPILOT_ACCESS_LOG": "false",
    }
    with ServiceProcess(env, tmp_path / "service.log") as svc:
        run_env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(tmp_path), "DCOPILOT_URL": svc.url,
                   "DCOPILOT_OPERATOR_KEY": keys["operator"], "DCOPILOT_INTEGRATOR_KEY": keys["integrator"]}  # fmt: skip
        out = subprocess.run(["bash", "-euo", "pipefail", "-c", code], cwd=tmp_path, env=run_env,
                             capture_output=True, text=True, timeout=120)  # fmt: skip
        assert out.returncode == 0, (
            f"{page.name} walk-through failed:\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
        )
        assert '"valid_until"' in out.stdout and '"derived"' in out.stdout
        auth = {"Authorization": f"Bearer {keys['operator']}"}
        # every page: each zone it created served a step that the history records
        zones = httpx.get(f"{svc.url}/v1/zones", headers=auth).json()["zones"]
        assert zones, f"{page.name}: the walk-through created no zone"
        for z in zones:
            steps = _wait_for_steps(svc.url, z["id"], auth)
            assert steps and steps[0]["mode"] in ("policy", "fallback"), (page.name, z["id"], steps)
        if page.name != "integration.md":
            return
        # the integration guide: its zone, its converted readings, one KPI step
        zone = httpx.get(f"{svc.url}/v1/zones/dc1-zone1", headers=auth).json()
        assert zone["time_zone"] == "Europe/Berlin"
        hist = httpx.get(f"{svc.url}/v1/zones/dc1-zone1/history", params={"format": "csv"}, headers=auth)
        (row,) = list(csv.DictReader(io.StringIO(hist.text)))
        assert float(row["obs_zone_air_temperature"]) == pytest.approx((75.6 - 32) / 1.8)
        kpi = httpx.get(f"{svc.url}/v1/zones/dc1-zone1/kpi", headers=auth).json()
        assert kpi["steps"] == 1 and kpi["hvac_energy_kwh"] == pytest.approx(21.4 * 0.25)


def _wait_for_steps(url: str, zone_id: str, auth: dict[str, str]) -> list[dict[str, object]]:
    """The zone's step records (written ~0.2 s after the answer), waiting up to 5 s for the first."""
    deadline = time.monotonic() + 5.0
    while True:
        steps = httpx.get(f"{url}/v1/zones/{zone_id}/history", headers=auth).json()["steps"]
        if steps or time.monotonic() > deadline:
            return steps
        time.sleep(0.05)
