"""Executors: local process pool (order, errors) and a small build on a local Ray instance."""

from __future__ import annotations

import importlib.util
import math

import pytest

from offline.executors import LocalExecutor, SerialExecutor, make_executor


def _boom(x: int) -> int:
    if x == 3:
        raise ValueError("three")
    return x


def test_local_pool_keeps_order_and_reraises():
    with LocalExecutor(2) as ex:
        assert ex.map(math.factorial, [5, 1, 3, 0]) == [120, 1, 6, 1]
        with pytest.raises(ValueError, match="three"):
            ex.map(_boom, [1, 2, 3])
    assert SerialExecutor().map(abs, [-1, 2]) == [1, 2]
    with pytest.raises(ValueError, match="unknown executor"):
        make_executor("dask")


@pytest.mark.slow
@pytest.mark.skipif(
    importlib.util.find_spec("ray") is None,
    reason="ray is not installed (optional extra: pip install -e '.[distributed]')",
)
def test_small_build_on_local_ray(tmp_path):
    from offline.common.config import load_config
    from offline.pipeline import build_family
    from policy_artefact import load_artefact

    overrides = [
        "executor.kind=ray",
        "executor.workers=2",
        "reward.fixed_source=-hvac_power",
        "experts.total_steps=4000",
        "evaluation.heldout_specs=2",
        "distill.epochs=10",
        "distill.dagger_rounds=0",
    ]
    cfg = load_config("a", budget="tiny", overrides=overrides)
    res = build_family("a", cfg, out_dir=tmp_path / "a", work_dir=tmp_path / "w", log=lambda *a: None)
    art = load_artefact(tmp_path / "a")
    build = art.manifest.build
    assert build is not None and build.executor is not None and build.executor.kind == "ray"
    assert res.timings["policy training"] > 0
