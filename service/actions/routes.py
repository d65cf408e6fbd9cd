"""The control-path routes, served as lean routes (:mod:`service.lean`): one step, or a batch of steps
for a BMS gateway that serves many zones per call.

A batch does not hold the event loop: it gives the loop back every :data:`YIELD_AFTER_S` of serving, and
batches are served one at a time (:attr:`ActionService.batch_gate`; the others wait without taking loop
turns), so a single action or a spec post arriving behind four 1000-step batches waits for one slice per
hop through the loop, not for whole batches (``scripts/bench_loop.py`` measures it). Steps are still served
on the loop, one at a time (the safety layer's per-zone state is the loop's): never interleaved.
"""

from __future__ import annotations

import time
from typing import Annotated, Any

import orjson
from fastapi import APIRouter, Path, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from pydantic import TypeAdapter, ValidationError

from service.actions.schemas import MAX_BATCH, ActionOut, ActionRequest, BatchOut, BatchRequest, BatchStep
from service.actions.service import ActionService
from service.auth import Permission
from service.deps import ControlPrincipal, authorize
from service.errors import DomainError, validation_error_detail
from service.lean import lean_route, parse_body, parse_path
from service.schemas import ERROR_RESPONSES, ZoneId

router = APIRouter(tags=["actions"], responses=ERROR_RESPONSES)
_ZONE = TypeAdapter(ZoneId)
JSON = "application/json"
YIELD_AFTER_S = 0.002  # a batch serves this long at most before other requests get the loop


_ZONE_IDS: dict[str, str] = {}  # path segment -> its valid zone id (bounded: a cache, not a registry)
_ZONE_IDS_MAX = 10_000


ACTION_TEMPLATE = "/v1/zones/{zone_id}/actions"
BATCH_TEMPLATE = "/v1/actions/batch"


def known_zone_id(segment: str) -> str | None:
    """The zone id of a path segment validated before (:mod:`service.actions.fast_path`), else None."""
    return _ZONE_IDS.get(segment)


def _zone_id(request: Request) -> str:
    """The path's zone id, validated (case folded, pattern) once per distinct segment."""
    raw = request.path_params["zone_id"]
    zone_id = _ZONE_IDS.get(raw)
    if zone_id is None:
        zone_id = parse_path(_ZONE, request, "zone_id")  # a refusal is not cached
        if len(_ZONE_IDS) < _ZONE_IDS_MAX:
            _ZONE_IDS[raw] = zone_id
    return zone_id


async def _serve_one(request: Request) -> Response:
    await authorize(request, Permission.CONTROL)
    zone_id = _zone_id(request)
    body = parse_body(ActionRequest, await request.body())
    actions: ActionService = request.app.state.actions
    return Response(orjson.dumps(await actions.serve(zone_id, body)), media_type=JSON)


def post_action(
    zone_id: Annotated[ZoneId, Path()], body: ActionRequest, _: ControlPrincipal
) -> ActionOut:  # pragma: no cover - the declaration; requests are served by _serve_one
    raise NotImplementedError


router.add_api_route(
    ACTION_TEMPLATE,
    post_action,
    methods=["POST"],
    response_model=ActionOut,
    route_class_override=lean_route(_serve_one),
    summary="The control step: observation in, setpoints out",
    description="Runs the zone's active generated policy (deterministic mean, physical units), then the "
    "safety layer: clamps to actuator bounds and rate limits, or replaces the policy with the conservative "
    "fallback controller when a reading is missing, non-finite, out of range or stale, when the zone "
    "violates its SLA by more than the margin, or when the zone has no active spec. `safety` says what it "
    "did and why.",
)


def _items(raw: bytes) -> list[Any]:
    """The batch's steps; the envelope (an object with 1..MAX_BATCH steps) must be right as a whole."""
    try:
        doc = orjson.loads(raw)
    except orjson.JSONDecodeError:
        parse_body(BatchRequest, raw)  # raises the usual invalid_request
        raise
    steps = doc.get("steps") if isinstance(doc, dict) else None
    if not isinstance(steps, list) or set(doc) != {"steps"} or not 1 <= len(steps) <= MAX_BATCH:
        parse_body(BatchRequest, raw)  # the envelope's own error
        raise RequestValidationError([{"type": "value_error", "loc": ("body", "steps"), "msg": "invalid"}])
    return steps


async def _serve_batch(request: Request) -> Response:
    await authorize(request, Permission.CONTROL)
    raw = await request.body()
    return Response(await batch_body(request.app.state.actions, raw), media_type=JSON)


async def batch_body(actions: ActionService, raw: bytes) -> bytes:
    """The batch's response body; one batch at a time (the others wait without taking loop turns)."""
    async with actions.batch_gate:
        return orjson.dumps(await _batch(actions, raw))


async def _batch(actions: ActionService, raw: bytes) -> dict[str, Any]:
    try:  # the common case: every step valid, validated at once by pydantic-core
        steps: list[BatchStep | dict[str, Any]] = list(parse_body(BatchRequest, raw).steps)
        problems: dict[int, dict[str, Any]] = {}
    except RequestValidationError:
        steps, problems = _validate_each(_items(raw))
    results: list[dict[str, Any]] = []
    clock = time.perf_counter
    until = clock() + YIELD_AFTER_S
    for i, step in enumerate(steps):
        if i in problems:
            results.append(problems[i])
            continue
        assert isinstance(step, BatchStep)
        try:
            results.append(await actions.serve(step.zone_id, step))
        except DomainError as exc:
            results.append({"zone_id": step.zone_id, "status": exc.status_code, "error": exc.detail()})
        if clock() > until:
            await actions.foreground.give_way()  # waiting requests run (interactive ones first)
            until = clock() + YIELD_AFTER_S
    failed = sum(1 for r in results if "error" in r)
    return {"results": results, "served": len(results) - failed, "failed": failed}


def _validate_each(items: list[Any]) -> tuple[list[BatchStep | dict[str, Any]], dict[int, dict[str, Any]]]:
    steps: list[BatchStep | dict[str, Any]] = []
    problems: dict[int, dict[str, Any]] = {}
    for i, item in enumerate(items):
        try:
            steps.append(BatchStep.model_validate_json(orjson.dumps(item)))
        except ValidationError as exc:
            errs = [{**e, "loc": ("steps", i, *e["loc"])} for e in exc.errors(include_url=False)]
            zone = item.get("zone_id") if isinstance(item, dict) else None
            problems[i] = {
                "zone_id": zone if isinstance(zone, str) else None,
                "status": 422,
                "error": validation_error_detail(errs),
            }
            steps.append({})
    return steps, problems


def post_actions_batch(
    body: BatchRequest, _: ControlPrincipal
) -> BatchOut:  # pragma: no cover - the declaration; requests are served by _serve_batch
    raise NotImplementedError


router.add_api_route(
    BATCH_TEMPLATE,
    post_actions_batch,
    methods=["POST"],
    response_model=BatchOut,
    route_class_override=lean_route(_serve_batch),
    summary="Control steps for many zones in one call (BMS gateways)",
    description=f"Up to {MAX_BATCH} steps, each the body of POST /v1/zones/{{zone_id}}/actions plus its "
    "zone_id. Every step is served on its own: a bad step gets its error (status and the usual error "
    "object) in its place in `results`, the others are served. The envelope itself (not an object with "
    f"1..{MAX_BATCH} steps, not JSON) is a 422 for the whole call.",
)
