"""CPN: the conditional policy network ``pi(a | s, e)`` distilled from the same pool as the hypernetwork
(the artefact's ``cpn.safetensors``), run in numpy."""

from __future__ import annotations

import safetensors.numpy

from offline.evaluation.base import Context, CPNController, Method
from offline.stages.distill import spec_bounds


def prepare(ctx: Context) -> Method:
    art = ctx.artefact
    if art is None or "cpn.safetensors" not in art.files:
        raise RuntimeError(f"family {ctx.fam.name}: the artefact has no cpn.safetensors")
    tensors = safetensors.numpy.load((art.path / "cpn.safetensors").read_bytes())
    low, high = spec_bounds(ctx.fam)
    return Method(
        key="cpn",
        label="CPN (conditional policy)",
        make=lambda specs: CPNController(ctx.fam, tensors, low, high, specs),
        info={"artefact": str(art.path), "hidden": art.manifest.cpn.hidden if art.manifest.cpn else None},
    )
