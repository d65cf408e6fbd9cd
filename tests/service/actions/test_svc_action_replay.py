"""The action path serves a recorded 200-step sequence exactly as the code before its optimisation did:
the same setpoints (to 1e-6 relative: the policy's float32 forward may round differently with another numpy
or CPU; a logic change moves them far more), the same controller, fallback reasons, overrides, messages, hand-off and
distrust state, SLA figures and derived values (fixture: ``data/action_replay.json``, recorded with
``tests/service/action_replay.py --record`` before the hot path was rewritten; the ``integration`` key,
added to the response later, was added to each recorded step as "direct" rather than re-recording).
Re-recorded on purpose for issue 24's load anticipation (the envelope predicts the coming step's IT load,
so with this scenario's utilisation swinging 0.2..0.8 the envelope moved the supply setpoint on 154 of the
200 steps, by up to 2.2 C through the path it then takes; every step kept its controller and reasons)."""

from __future__ import annotations

import json
import math
from typing import Any

from action_replay import FIXTURE, action_service, canonical, decisions

# float32 policy outputs (7 significant digits) pass through the float64 safety layer: seen here on another
# machine, 257 values differed by up to 2.4e-7 of 17.4 C; 1e-6 leaves that headroom and nothing more
REL, ABS = 1e-6, 1e-9


def _diff(want: Any, got: Any, where: str) -> list[str]:
    if isinstance(want, dict) and isinstance(got, dict):
        if set(want) != set(got):
            return [f"{where}: keys {sorted(set(want) ^ set(got))} differ"]
        return [d for k in want for d in _diff(want[k], got[k], f"{where}.{k}")]
    if isinstance(want, list) and isinstance(got, list):
        if len(want) != len(got):
            return [f"{where}: {len(got)} items, recorded {len(want)}"]
        return [
            d for i, (w, g) in enumerate(zip(want, got, strict=True)) for d in _diff(w, g, f"{where}[{i}]")
        ]
    if isinstance(want, float) and isinstance(got, (float, int)) and not isinstance(got, bool):
        return [] if math.isclose(want, got, rel_tol=REL, abs_tol=ABS) else [f"{where}: {got!r} != {want!r}"]
    return [] if type(want) is type(got) and want == got else [f"{where}: {got!r} != {want!r}"]


def test_recorded_steps_replay_identically() -> None:
    want = json.loads(FIXTURE.read_text())
    with action_service() as actions:
        got = canonical(decisions(actions))
    assert len(got) == len(want) == 200
    problems = _diff(want, got, "steps")
    assert not problems, f"{len(problems)} differences, first: {problems[:5]}"
    # the sequence exercises what it is meant to: policy and fallback, every kind of override
    assert {r["mode"] for r in got} == {"policy", "fallback"}
    kinds = {o["kind"] for r in got for o in r["safety"]["overrides"]}
    assert {"envelope", "rate_limit"} <= kinds
    reasons = {x for r in got for x in r["safety"]["fallback_reasons"]}
    assert {"sla_violation", "recovering", "missing", "out_of_range", "stale", "policy_distrusted"} <= reasons
