"""One vocabulary for the safety layer (service.actions.safety.vocabulary): the response schemas, the
OpenAPI document, the metrics' label vocabularies and the recorded wire values all spell it the same.

The two copies this replaced disagreed on "fallback": ``metrics.OVERRIDE_KINDS`` listed it as an override
kind, the response's ``Override.kind`` did not. The response is right: the layer never changes one of the
policy's setpoints with a kind "fallback"; "fallback" is the *controller*, and the safety counter's
``kind`` label carries it beside the override kinds (one sample per fallback reason)."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import yaml
from prometheus_client.parser import text_string_to_metric_families

from service.actions.safety import Controller, Decision, FallbackReason, OverrideKind
from service.actions.schemas import Handoff, Override, Safety
from service.metrics import CONTROLLERS, FALLBACK_REASONS, OVERRIDE_KINDS, ServiceMetrics
from service.settings import Settings

ROOT = Path(__file__).resolve().parents[3]


def _enum(schema: dict, ref_or_field: dict) -> list[str]:
    ref = ref_or_field.get("$ref") or ref_or_field.get("items", {}).get("$ref")
    return list(schema["$defs"][ref.rsplit("/", 1)[1]]["enum"]) if ref else list(ref_or_field["enum"])


def test_the_schemas_use_the_enums_with_the_wire_strings():
    assert _enum(Override.model_json_schema(), Override.model_json_schema()["properties"]["kind"]) == [
        "clamp",
        "rate_limit",
        "envelope",
    ]
    safety = Safety.model_json_schema()
    assert _enum(safety, safety["properties"]["controller"]) == ["policy", "fallback"]
    assert _enum(safety, safety["properties"]["fallback_reasons"]) == [r.value for r in FallbackReason]
    assert _enum(Handoff.model_json_schema(), Handoff.model_json_schema()["properties"]["state"]) == [
        "policy",
        "fallback",
    ]
    api = yaml.safe_load((ROOT / "openapi.yaml").read_text())["components"]["schemas"]
    assert api["OverrideKind"]["enum"] == [k.value for k in OverrideKind]
    assert api["FallbackReason"]["enum"] == [r.value for r in FallbackReason]
    assert api["Controller"]["enum"] == [c.value for c in Controller]


def test_metrics_label_vocabularies_are_the_enums_and_the_kind_label_adds_the_fallback():
    assert "fallback" not in {k.value for k in OverrideKind}  # not an override kind (the response's view)
    assert OVERRIDE_KINDS == (
        "clamp",
        "rate_limit",
        "envelope",
        "fallback",
    )  # the safety counter's kind label
    assert tuple(r.value for r in FallbackReason) == FALLBACK_REASONS
    assert CONTROLLERS == ("policy", "fallback")


def test_every_kind_label_the_service_emits_is_in_the_metrics_vocabulary():
    """A fallback step with a clamp: the samples ActionService writes carry kind clamp (per action) and
    kind fallback (per reason), both in OVERRIDE_KINDS, the reason label a FallbackReason."""
    from service.actions.series import ZoneSeries
    from service.actions.service import ActionService

    m = ServiceMetrics()
    fake = SimpleNamespace(_m=m, _s=Settings(database_url="sqlite://"))
    clamp = {"action": "airflow_fraction", "kind": OverrideKind.CLAMP, "requested": 2.0, "applied": 1.0}
    d = Decision(
        np.zeros(2), Controller.FALLBACK, [FallbackReason.STALE, FallbackReason.NO_POLICY], ["m", "m"], [clamp],
        None, None, 0.0, False, False, {}, (None, None),
    )  # fmt: skip
    series = ZoneSeries(m, "z", "a")
    ActionService._observe(fake, series, d, {}, SimpleNamespace(meters=None), 1e-5)  # type: ignore[arg-type]
    from prometheus_client import generate_latest

    samples = [
        s.labels
        for fam in text_string_to_metric_families(generate_latest(m.registry).decode())
        for s in fam.samples
        if s.name == "dcopilot_safety_overrides_total"
    ]
    assert sorted((s["kind"], s["reason"]) for s in samples) == [
        ("clamp", "airflow_fraction"),
        ("fallback", "no_policy"),
        ("fallback", "stale"),
    ]
    assert {s["kind"] for s in samples} <= set(OVERRIDE_KINDS)
    actions = [
        s.labels["mode"]
        for fam in text_string_to_metric_families(generate_latest(m.registry).decode())
        for s in fam.samples
        if s.name == "dcopilot_actions_total"
    ]
    assert actions == ["fallback"]


def test_the_recorded_wire_values_are_in_the_vocabulary():
    """The action-replay fixture (recorded before the enums) speaks only these words."""
    steps = json.loads((ROOT / "tests/service/data/action_replay.json").read_text())
    kinds = {o["kind"] for s in steps for o in s["safety"]["overrides"]}
    reasons = {r for s in steps for r in s["safety"]["fallback_reasons"]}
    modes = {s["mode"] for s in steps} | {s["safety"]["handoff"]["state"] for s in steps}
    assert kinds == {k.value for k in OverrideKind}
    assert reasons <= {r.value for r in FallbackReason} and len(reasons) >= 6
    assert modes == {c.value for c in Controller}
