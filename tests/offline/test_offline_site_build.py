"""Site artefacts from the offline CLI: ``python -m offline build --family a --scene FILE [--site NAME]``
trains on that calibrated scene only and writes ``models/a@<site>`` with the scene pinned inside."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from offline.__main__ import main
from offline.common.config import ConfigError, load_config
from offline.manifest import SiteBuild
from offline.pipeline import build_family
from plant.scene import SCENE_DIR, load_scene_doc
from plant.spec import get_family
from policy_artefact import ArtefactError, load_artefact
from policy_artefact.pins import PINS_FILE, read_pins


def _calibrated_scene(path: Path) -> Path:
    """A full scene document like ``plant identify --out`` writes: the independent plant of issue 10
    (0.3 kW servers, 0.13 kg/s of supply air per server, +6.7 %/K above 20 C), which family a's nominal
    training does not cover."""
    doc = load_scene_doc(SCENE_DIR / "variants" / "z1-independent.yaml")
    doc.pop("variant", None)
    path.write_text("# Calibrated by a test (from the z1-independent variant).\n" + yaml.safe_dump(doc))
    return path


def test_cli_refuses_bad_site_options(tmp_path: Path, capsys) -> None:
    scene = _calibrated_scene(tmp_path / "hall_2.yaml")
    cases = [
        (["--site", "x"], "--site: needs --scene"),
        (["--scene", str(scene)], "pass --site NAME"),  # the stem 'hall_2' is not a site id
        (["--scene", str(scene), "--site", "Hall-2"], "site id 'Hall-2' is invalid"),
        (["--scene", str(tmp_path / "nope.yaml"), "--site", "x"], "not found"),
        (["--scene", str(scene), "--site", "x", "--set", "env.plants=[nominal]"], "--set env.plants"),
    ]
    for extra, needle in cases:
        assert main(["build", "--family", "a", "--budget", "tiny", *extra]) == 2, extra
        assert needle in capsys.readouterr().err, extra
    assert main(["build", "--family", "all", "--scene", str(scene), "--site", "x"]) == 2
    assert "one family" in capsys.readouterr().err


def test_build_family_refuses_plants_other_than_the_site_scene(tmp_path: Path) -> None:
    scene = _calibrated_scene(tmp_path / "site.yaml")
    cfg = load_config("a", budget="tiny")  # env.plants = [nominal]
    with pytest.raises(ConfigError, match=r"env\.plants: a site artefact trains on its scene only"):
        build_family("a", cfg, site=SiteBuild("site", scene), out_dir=tmp_path / "o", log=lambda *a: None)


@pytest.mark.slow  # a tiny build: ~50 s on the shared 2-core machine
def test_tiny_site_build(tmp_path: Path, monkeypatch) -> None:
    """A site build with the committed artefacts' recipe (MPC teacher, previous-action inputs)."""
    scene = _calibrated_scene(tmp_path / "Site-X.yaml")
    monkeypatch.chdir(tmp_path)  # default folders: models/a@site-x, runs/build_a@site-x
    recipe = ["--set", "teacher.kind=mpc", "--set", "env.previous_action=true"]
    assert (
        main(
            [
                "build",
                "--family",
                "a",
                "--scene",
                "Site-X.yaml",
                "--budget",
                "tiny",
                "--workers",
                "2",
                *recipe,
            ]
        )
        == 0
    )
    folder = tmp_path / "models" / "a@site-x"
    art = load_artefact(folder)
    assert (art.family, art.base_family, art.site) == ("a@site-x", "a", "site-x")
    m = art.manifest
    assert m.site is not None and m.build is not None
    assert m.site.scene_file == "scene.yaml" and art.files["scene.yaml"] == m.site.scene_sha256
    assert (folder / "scene.yaml").read_bytes() == scene.read_bytes()
    assert m.build.plants == [str(scene.resolve())]
    resolved = yaml.safe_load((folder / "resolved_config.yaml").read_text())
    assert resolved["env"]["plants"] == [str(scene.resolve())] and resolved["family"] == "a"
    # the telemetry estimator's power line is the site's (0 idle, 0.3 kW peak), not the nominal 0.5/1.0
    assert m.mu_estimator is not None
    assert m.mu_estimator.as_json() == {
        "kind": "linear_power",
        "idle_kw_per_unit": 0.0,
        "peak_kw_per_unit": 0.3,
    }
    assert [v.name for v in m.mu] == [v.name for v in get_family("a").mu]  # served as family a
    assert read_pins(tmp_path / "models" / PINS_FILE) == {"a@site-x": art.version_hash}
    assert (tmp_path / "runs" / "build_a@site-x" / "makespan.txt").is_file()
    assert m.evaluation.summary["hyper_s0"]["mean_temperature_violation"] >= 0
    assert m.teacher is not None and m.teacher["kind"] == "mpc" and resolved["teacher"]["kind"] == "mpc"
    assert art.previous_actions == {
        "previous_supply_air_temperature_setpoint": "supply_air_temperature_setpoint",
        "previous_airflow_fraction": "airflow_fraction",
    }

    from service.families.repository import discover

    found = discover(tmp_path / "models")
    assert list(found.artefacts) == ["a@site-x"] and not found.errors
    (folder / "scene.yaml").write_text(scene.read_text() + "# edited\n")
    with pytest.raises(ArtefactError) as e:
        load_artefact(folder)
    assert e.value.file == "scene.yaml"
    assert discover(tmp_path / "models").reasons == {"a@site-x": "malformed"}
