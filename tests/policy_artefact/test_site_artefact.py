"""Site artefacts (family ``<base>@<site>``): the ``site`` block, the pinned calibrated scene, refusals."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
from artefact_fixtures import make_test_artefact

from plant.spec import get_family
from policy_artefact import ArtefactError, load_artefact, site_family_id, split_family_id, validate_site_name
from policy_artefact.pins import PINS_FILE, read_pins

SCENE = b"# calibrated by a test\nname: site-x\n"


@pytest.fixture()
def site_art(tmp_path: Path):
    return make_test_artefact(
        tmp_path / "a@site-x", get_family("a").as_dict(), 0, hidden=(16,), hyper_hidden=(32,), embed_dim=8,
        site="site-x", scene=SCENE,
    )  # fmt: skip


def test_site_artefact_roundtrip(site_art, tmp_path: Path) -> None:
    art = load_artefact(site_art.path)
    assert (art.family, art.base_family, art.site) == ("a@site-x", "a", "site-x")
    block = art.manifest.site
    assert block is not None and block.as_json() == {
        "base_family": "a",
        "site": "site-x",
        "scene_file": "scene.yaml",
        "scene_sha256": hashlib.sha256(SCENE).hexdigest(),
    }
    assert art.files["scene.yaml"] == block.scene_sha256  # pinned by the manifest like any file
    assert art.scene_path is not None and art.scene_path.read_bytes() == SCENE
    assert read_pins(tmp_path / PINS_FILE)["a@site-x"] == art.version_hash
    base = make_test_artefact(tmp_path / "a", get_family("a").as_dict(), 0, hidden=(16,), hyper_hidden=(32,))
    assert (base.family, base.base_family, base.site, base.scene_path) == ("a", "a", None, None)
    assert base.manifest.site is None and "site" not in base.manifest.to_json()


def test_tampered_scene_is_refused(site_art) -> None:
    (site_art.path / "scene.yaml").write_bytes(SCENE.replace(b"site-x", b"site-y"))
    with pytest.raises(ArtefactError) as e:
        load_artefact(site_art.path)
    assert e.value.file == "scene.yaml" and "sha256" in str(e.value)
    (site_art.path / "scene.yaml").unlink()
    with pytest.raises(ArtefactError) as e:
        load_artefact(site_art.path)
    assert e.value.file == "scene.yaml" and "missing" in str(e.value)


@pytest.mark.parametrize(
    ("mutate", "field", "needle"),
    [
        (lambda m: m.update(family="a@Site_X"), "family", "[a-z0-9-]{1,40}"),
        (lambda m: m.update(family="a@"), "family", "site id ''"),
        (lambda m: m.update(family="a@" + "x" * 41), "family", "[a-z0-9-]{1,40}"),
        (lambda m: m.update(family="a@b@c"), "family", "site id 'b@c'"),
        (lambda m: m.update(family="@site-x"), "family", "base family ''"),
        (lambda m: m.pop("site"), "site", "needs a site block"),
        (lambda m: m.update(family="a"), "site", "only a site family"),
        (lambda m: m.update(site="site-x"), "site", "must be an object"),
        (lambda m: m["site"].update(site="site-y"), "site.site", "'site-y'"),
        (lambda m: m["site"].update(base_family="c"), "site.base_family", "says 'a'"),
        (lambda m: m["site"].pop("scene_file"), "site.scene_file", "is missing"),
        (lambda m: m["site"].update(scene_file=""), "site.scene_file", "non-empty string"),
        (lambda m: m["site"].update(scene_file="other.yaml"), "site.scene_file", "not listed in files"),
        (lambda m: m["site"].update(scene_file="../scene.yaml"), "site.scene_file", "plain file name"),
        (lambda m: m["site"].update(scene_sha256="0" * 64), "site.scene_sha256", "does not match"),
    ],
)
def test_malformed_site_manifest_names_the_field(site_art, mutate, field: str, needle: str) -> None:
    mpath = site_art.path / "manifest.json"
    m = json.loads(mpath.read_text())
    mutate(m)
    mpath.write_text(json.dumps(m))
    with pytest.raises(ArtefactError) as e:
        load_artefact(site_art.path)
    assert e.value.field == field and e.value.file == "manifest.json"
    assert needle in str(e.value) and field.split(".")[0] in str(e.value), str(e.value)


def test_family_id_helpers() -> None:
    assert split_family_id("a") == ("a", None)
    assert split_family_id("e@hall-2") == ("e", "hall-2")
    assert site_family_id("a", "dc1") == "a@dc1"
    assert validate_site_name("x" * 40) == "x" * 40
    for bad in ("", "Site", "site_x", "x" * 41, "a.b", 3):
        with pytest.raises(ValueError, match="site id"):
            validate_site_name(bad)
    with pytest.raises(ValueError, match="base family"):
        site_family_id("A", "dc1")
