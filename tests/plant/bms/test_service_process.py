"""plant.bms.service_process: a service that does not become ready says why."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from plant.bms.service_process import ServiceProcess, emulator_env

MODELS = Path(__file__).resolve().parents[3] / "models"


def test_a_service_that_never_gets_ready_quotes_its_readyz_answer(tmp_path: Path) -> None:
    """A models folder that also holds a folder without a manifest (a build's work folder) is refused by
    design; the wait must name that folder instead of only pointing at the log."""
    models = tmp_path / "models"
    models.mkdir()
    (models / "a").symlink_to(MODELS / "a", target_is_directory=True)
    shutil.copy(MODELS / "artefact-pins.json", models / "artefact-pins.json")
    (models / "a_work").mkdir()
    (models / "a_work" / "pool.npz").write_bytes(b"")
    env, _ = emulator_env(f"sqlite:///{tmp_path / 'db.sqlite'}", models, "test", {})
    svc = ServiceProcess(env, tmp_path / "service.log", ready_timeout_s=10.0)
    with pytest.raises(RuntimeError, match=r"/readyz said 503 .*a_work"):
        svc.start()
    assert svc.proc is None  # stopped, not left running
