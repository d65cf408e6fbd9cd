"""Static properties: no plant/offline/RL imports in the service or the artefact contract, openapi.yaml up to date, CLI migrate."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from sqlalchemy import create_engine, inspect

ROOT = Path(__file__).resolve().parents[3]
FORBIDDEN = ("plant", "offline", "gymnasium", "stable_baselines3", "torch")
HEAD = sorted(p.name.split("_", 1)[0] for p in (ROOT / "service/migrations/versions").glob("[0-9]*.py"))[-1]


def test_service_imports_no_plant_offline_or_rl():
    code = (
        "import json, sys\n"
        "import service.__main__, service.app\n"
        "from service.app import create_app\n"
        "create_app()\n"
        f"print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in {FORBIDDEN!r})))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def test_policy_artefact_imports_no_torch_plant_offline_or_service():
    """The artefact contract (every module of it) sits below its writer (offline) and its reader (service)."""
    forbidden = ("torch", "plant", "offline", "service", "gymnasium", "stable_baselines3")
    code = (
        "import json, sys\n"
        "import importlib, pkgutil, policy_artefact\n"
        "for m in pkgutil.iter_modules(policy_artefact.__path__):\n"
        "    importlib.import_module('policy_artefact.' + m.name)\n"
        f"print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in {forbidden!r})))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def test_openapi_yaml_has_not_drifted():
    gen = ROOT / "scripts" / "gen_openapi.py"
    r = subprocess.run([sys.executable, str(gen), "--check"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_migrate_and_create_key_commands(tmp_path):
    url = f"sqlite:///{tmp_path / 'm.db'}"
    env = {**os.environ, "DCOPILOT_DATABASE_URL": url}
    r = subprocess.run(
        [sys.executable, "-m", "service", "migrate"], cwd=ROOT, env=env, capture_output=True, text=True
    )
    assert r.returncode == 0 and f"revision {HEAD} (was empty)" in r.stdout, r.stderr
    assert "INFO" not in r.stdout + r.stderr  # quiet: no migration log lines on an admin command
    tables = set(inspect(create_engine(url)).get_table_names())
    assert {
        "zones",
        "spec_revisions",
        "policies",
        "telemetry_aggregates",
        "action_steps",
        "api_keys",
    } <= tables
    r = subprocess.run(
        [sys.executable, "-m", "service", "create-key", "--role", "viewer", "--name", "ci"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0 and r.stdout.strip().startswith("dcp_"), r.stderr
    # quiet: no migration lines; the one INFO line is the key's audit line
    info = [x for x in r.stderr.splitlines() if " INFO " in x]
    assert len(info) == 1 and "dcopilot.audit: audit key.created" in info[0], r.stderr
    assert "shown only once" in r.stderr


def test_console_assets_are_package_data():
    """Every file the console and /docs serve is in the wheel (pyproject package-data globs)."""
    import fnmatch
    import tomllib

    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"][
        "service"
    ]
    static = ROOT / "service" / "console" / "static"
    files = [p.relative_to(ROOT / "service").as_posix() for p in static.rglob("*") if p.is_file()]
    assert len(files) >= 10 and "console/static/vendor/swagger-ui/swagger-ui-bundle.js" in files
    missing = [
        f for f in files if not any(fnmatch.fnmatchcase(f, g) and f.count("/") == g.count("/") for g in globs)
    ]
    assert missing == []
