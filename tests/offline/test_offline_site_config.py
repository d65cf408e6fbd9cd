"""``offline build --scene`` builds with the family's recorded configuration by default (issue 25: the
documented command used the packaged PPO defaults instead of the MPC recipe that made models/a)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

import offline.pipeline
from offline.__main__ import main, site_config
from plant.scene import SCENE_DIR, load_scene_doc

ROOT = Path(__file__).resolve().parents[2]


def _scene(path: Path) -> Path:
    doc = load_scene_doc(SCENE_DIR / "variants" / "z1-independent.yaml")
    doc.pop("variant", None)
    path.write_text(yaml.safe_dump(doc))
    return path


def test_site_config_choice(tmp_path: Path, capsys) -> None:
    models = tmp_path / "models"
    (models / "a").mkdir(parents=True)
    assert site_config("a", None, "default", models) is None  # no recorded config: packaged defaults
    assert "does not exist" in capsys.readouterr().err
    (models / "a" / "resolved_config.yaml").write_text("family: a\n")
    assert site_config("a", None, "default", models) == str(models / "a" / "resolved_config.yaml")
    assert "the family's recorded configuration" in capsys.readouterr().err
    assert site_config("a", "mine.yaml", "default", models) == "mine.yaml"
    assert "(--config)" in capsys.readouterr().err
    assert site_config("a", None, "tiny", models) is None
    assert "--budget tiny" in capsys.readouterr().err


def test_build_scene_uses_the_recorded_recipe(tmp_path: Path, monkeypatch, capsys) -> None:
    seen: dict[str, Any] = {}

    def fake_build(family: str, cfg: Any, **kw: Any) -> None:
        seen["cfg"], seen["site"] = cfg, kw["site"]

    monkeypatch.setattr(offline.pipeline, "build_family", fake_build)
    scene = _scene(tmp_path / "site-x.yaml")
    monkeypatch.chdir(ROOT)  # models/a/resolved_config.yaml, the committed recipe
    assert main(["build", "--family", "a", "--scene", str(scene)]) == 0
    recorded = yaml.safe_load((ROOT / "models" / "a" / "resolved_config.yaml").read_text())
    cfg = seen["cfg"]
    assert cfg.teacher.kind == recorded["teacher"]["kind"] == "mpc"
    assert cfg.env.plants == [str(scene.resolve())]  # the site's scene, not the recorded plants
    assert "recorded configuration models/a/resolved_config.yaml" in capsys.readouterr().err


@pytest.mark.parametrize("flag", [["--budget", "tiny"], ["--config", "offline/configs/default.yaml"]])
def test_budget_or_config_choose_otherwise(flag: list[str], tmp_path: Path, monkeypatch) -> None:
    seen: dict[str, Any] = {}
    monkeypatch.setattr(offline.pipeline, "build_family", lambda f, cfg, **kw: seen.setdefault("cfg", cfg))
    scene = _scene(tmp_path / "site-x.yaml")
    monkeypatch.chdir(ROOT)
    assert main(["build", "--family", "a", "--scene", str(scene), *flag]) == 0
    assert seen["cfg"].teacher.kind != "mpc"
