"""docs/onboarding.md runs verbatim: its shell block (between the onboarding markers) generates a trend log
and onboards it with a tiny build budget; the artefact it leaves carries the extrapolation marks."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_walkthrough import walkthrough  # noqa: E402

PAGE = ROOT / "docs" / "onboarding.md"


def test_the_page_has_the_walkthrough() -> None:
    code = walkthrough(PAGE.read_text(), "<!-- onboarding:begin -->", "<!-- onboarding:end -->")
    assert "python -m offline onboard" in code and "python -m plant trendlog" in code


@pytest.mark.slow
def test_onboarding_walkthrough_runs(tmp_path: Path) -> None:
    code = walkthrough(PAGE.read_text(), "<!-- onboarding:begin -->", "<!-- onboarding:end -->")
    py = Path(sys.executable).parent
    env = {**os.environ, "PATH": f"{py}:{os.environ.get('PATH', '/usr/bin:/bin')}", "PYTHONPATH": str(ROOT)}
    # `python -m offline build` reads models/<family>/resolved_config.yaml relative to the working dir
    (tmp_path / "models").symlink_to(ROOT / "models")
    r = subprocess.run(["bash", "-euo", "pipefail", "-c", code], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=900)  # fmt: skip
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "[onboard 4/4 acceptance] done" in r.stdout
    out = tmp_path / "site" / "onboard"
    manifest = json.loads((out / "models" / "a@hall3" / "manifest.json").read_text())
    marks = {e["parameter"] for e in manifest["mu_estimator"]["extrapolated"]}
    assert {"idle_fraction", "inlet_sensitivity"} <= marks
    pins = json.loads((out / "models" / "artefact-pins.json").read_text())["artefacts"]
    assert "a@hall3" in pins
    acc = json.loads((out / "acceptance.md").read_text().strip().splitlines()[-1])["acceptance"]
    assert acc["steps"] > 700 and acc["logged_hvac_kwh"] > 0
