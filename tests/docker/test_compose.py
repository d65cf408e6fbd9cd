"""docker/: the compose file, Dockerfile, Prometheus and Grafana files are consistent with the repository.

There is no Docker engine here, so the checks are what can be checked: `docker compose config` where the
compose client is installed, and that every file, build target, command and metric they name exists.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
DOCKER = ROOT / "docker"
COMPOSE = DOCKER / "docker-compose.yml"


def _compose() -> dict:
    return yaml.safe_load(COMPOSE.read_text())


def _has_compose_client() -> bool:
    if shutil.which("docker") is None:
        return False
    return subprocess.run(["docker", "compose", "version"], capture_output=True).returncode == 0


@pytest.mark.skipif(
    not _has_compose_client(), reason="the docker compose client plugin is not installed here"
)
def test_docker_compose_config_accepts_the_file() -> None:
    out = subprocess.run(
        ["docker", "compose", "-f", str(COMPOSE), "config", "--quiet"], capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr


def test_compose_services_and_healthchecks() -> None:
    doc = _compose()
    assert set(doc["services"]) == {"postgres", "service", "emulator", "prometheus", "grafana"}
    assert "healthcheck" in doc["services"]["postgres"] and "pgdata" in doc["volumes"]
    svc = doc["services"]["service"]
    assert svc["depends_on"]["postgres"]["condition"] == "service_healthy"
    assert svc["environment"]["DCOPILOT_DATABASE_URL"].startswith("postgresql+psycopg://")
    assert "operator:" in svc["environment"]["DCOPILOT_API_KEYS"]
    assert doc["services"]["emulator"]["depends_on"]["service"]["condition"] == "service_healthy"


def test_build_contexts_targets_and_copied_paths_exist() -> None:
    doc = _compose()
    dockerfile_text = (DOCKER / "Dockerfile").read_text()
    targets = set(re.findall(r"^FROM \S+ AS (\S+)", dockerfile_text, flags=re.M))
    for name, svc in doc["services"].items():
        if "build" not in svc:
            continue
        ctx = (DOCKER / svc["build"]["context"]).resolve()
        assert ctx == ROOT, name
        assert (ctx / svc["build"]["dockerfile"]).is_file(), name
        assert svc["build"]["target"] in targets, name
    for src in re.findall(r"^COPY (?!--from)(?:--chown=\S+ )?(.+) \S+$", dockerfile_text, flags=re.M):
        for part in src.split():
            assert (ROOT / part).exists(), f"Dockerfile copies {part}, which is not in the repository"
    assert "USER dcopilot" in dockerfile_text and "HEALTHCHECK" in dockerfile_text
    assert "COPY policy_artefact ./policy_artefact" in dockerfile_text


def test_mounted_files_exist() -> None:
    for name, svc in _compose()["services"].items():
        for vol in svc.get("volumes", []):
            src = vol.split(":")[0]
            if src.startswith("."):
                assert (DOCKER / src).exists(), f"{name} mounts {src}, which does not exist"


@pytest.mark.parametrize("service", ["service", "emulator"])
def test_compose_commands_are_real_entry_points(service: str) -> None:
    """The compose command runs here too (same entry points as the no-Docker demo): `--help` parses."""
    cmd = _compose()["services"][service]["command"]
    assert cmd[:2] == ["python", "-m"]
    module, sub = cmd[2], cmd[3]
    out = subprocess.run(
        [sys.executable, "-m", module, sub, "--help"], capture_output=True, text=True, cwd=ROOT
    )
    assert out.returncode == 0, out.stderr
    for flag in (a for a in cmd[4:] if a.startswith("--")):
        assert flag in out.stdout, f"{' '.join(cmd)}: {flag} is not an option of {module} {sub}"


def test_prometheus_scrapes_the_service() -> None:
    prom = yaml.safe_load((DOCKER / "prometheus" / "prometheus.yml").read_text())
    job = prom["scrape_configs"][0]
    assert job["metrics_path"] == "/metrics"
    assert job["static_configs"][0]["targets"] == ["service:8000"]


def _dashboard() -> dict:
    return json.loads((DOCKER / "grafana" / "dashboards" / "dcopilot.json").read_text())


def test_dashboard_queries_use_metrics_the_service_defines() -> None:
    metrics_src = (ROOT / "service" / "metrics.py").read_text()
    defined = set(re.findall(r'"(dcopilot_[a-z_]+)"', metrics_src))
    dash = _dashboard()
    titles = [p["title"] for p in dash["panels"]]
    for needed in (
        "temperature",
        "violation",
        "PUE",
        "WUE",
        "generation",
        "Action latency",
        "Safety",
        "revisions",
        "SLA state",
        "Fallback",
        "distrusted",
        "HTTP errors",
        "up",
    ):
        assert any(needed.lower() in t.lower() for t in titles), needed
    for panel in dash["panels"]:
        for target in panel["targets"]:
            for name in re.findall(r"dcopilot_[a-z_]+", target["expr"]):
                base = re.sub(r"_(bucket|count|sum|total)$", "", name)
                assert base in defined, (
                    f"panel {panel['title']!r} queries {name}, not defined in service/metrics.py"
                )
    ds = yaml.safe_load((DOCKER / "grafana" / "provisioning" / "datasources" / "prometheus.yml").read_text())
    assert ds["datasources"][0]["uid"] == "prometheus"


def test_dashboard_has_a_zone_variable_units_and_rates() -> None:
    dash = _dashboard()
    (var,) = [v for v in dash["templating"]["list"] if v["name"] == "zone"]
    assert var["includeAll"] and "label_values(" in var["definition"] and ", zone)" in var["definition"]
    for panel in dash["panels"]:
        assert panel["fieldConfig"]["defaults"].get("unit"), f"panel {panel['title']!r} has no unit"
        for target in panel["targets"]:
            expr = target["expr"]
            if "dcopilot_zone_" in expr:  # every per-zone series follows the zone variable
                assert 'zone=~"$zone"' in expr, f"{panel['title']!r}: {expr}"
            for counter in re.findall(r"[a-z_]+_total\b", expr):  # counters are shown as rates, never raw
                assert re.search(rf"(rate|increase)\({counter}", expr), (
                    f"{panel['title']!r}: raw counter {expr}"
                )
    (revisions,) = [p for p in dash["panels"] if "revisions" in p["title"].lower()]
    assert "rate(dcopilot_spec_revisions_total" in revisions["targets"][0]["expr"]
    ids = [p["id"] for p in dash["panels"]]
    assert len(set(ids)) == len(ids)


def test_service_image_is_ready_checked_and_writes_its_database_as_the_user() -> None:
    text = (DOCKER / "Dockerfile").read_text()
    service = text[text.index("AS service\n") :]
    (health,) = re.findall(r"HEALTHCHECK[^\n]*\\\n\s*CMD (.+)", service)
    assert "/readyz" in health and "/healthz" not in health
    url = re.search(r"DCOPILOT_DATABASE_URL=(\S+)", service).group(1)
    assert url.startswith("sqlite:////")
    db_dir = str(Path(url.removeprefix("sqlite:///")).parent)
    assert re.search(rf"install -d -o dcopilot -g dcopilot {re.escape(db_dir)}\b", service)
    assert service.index("install -d -o dcopilot") < service.index("USER dcopilot")


@pytest.mark.parametrize(("image", "extra"), [("service", "service"), ("emulator", "plant")])
def test_images_install_the_lock_which_satisfies_pyproject(image: str, extra: str) -> None:
    import tomllib

    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name

    text = (DOCKER / "Dockerfile").read_text()
    lock_name = f"requirements-{image}.lock"
    assert f"COPY docker/{lock_name} ./" in text
    assert f"pip install --no-deps -r {lock_name} && pip install --no-deps . && pip check" in text
    pins = {}
    for line in (DOCKER / lock_name).read_text().splitlines():
        if line and not line.startswith("#"):
            name, version = line.split("==")
            pins[canonicalize_name(name)] = version
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    for spec in project["dependencies"] + project["optional-dependencies"][extra]:
        req = Requirement(spec)
        name = canonicalize_name(req.name)
        if name == "dcopilot":
            continue
        assert name in pins, f"{lock_name} lacks {req.name} (python scripts/lock_deps.py)"
        assert req.specifier.contains(pins[name], prereleases=True), (
            f"{lock_name}: {name}=={pins[name]} vs {req}"
        )
    assert re.search(r"^ARG PYTHON_IMAGE=python:\d+\.\d+\.\d+-slim-\w+", text, flags=re.M)  # a patch release
    # Neither image carries torch: the service serves with the numpy runtime of policy_artefact.
    assert "torch" not in pins and not re.search(r"^RUN .*torch", text, flags=re.M)


def test_docs_say_compose_v2_is_required() -> None:
    ops = (ROOT / "docs" / "operations.md").read_text()
    assert "Compose v2" in ops and "docker compose" in ops
    assert "docker-compose " not in ops.replace("docker-compose.yml", "")  # no v1 command line
