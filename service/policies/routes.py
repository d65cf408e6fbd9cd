from __future__ import annotations

from typing import Annotated, Literal

import orjson
from fastapi import APIRouter, Query
from fastapi.responses import Response

from service.auth import Permission
from service.deps import CacheDep, PrincipalFor
from service.policies.schemas import PolicyOut, PolicyWeightsJson
from service.policies.service import export_weights, policy_view
from service.schemas import ERROR_RESPONSES, ZoneId

router = APIRouter(prefix="/v1/zones/{zone_id}/policy", tags=["policies"], responses=ERROR_RESPONSES)


@router.get("", response_model=PolicyOut, summary="The zone's active generated policy")
def get_policy(zone_id: ZoneId, cache: CacheDep, _: PrincipalFor(Permission.READ)) -> dict:
    return policy_view(cache.get(zone_id))


@router.get(
    "/weights",
    summary="Download the active policy's weights for edge deployment",
    description="safetensors (default): one tensor per main-policy layer (l0.weight, l0.bias, …, mu.weight, "
    "mu.bias, log_std) and a JSON 'policy' metadata entry with names, bounds, normalisation and the action "
    "mapping. format=json: the flat theta with its layout.",
    responses={
        200: {
            "content": {
                "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
                "application/json": {
                    "schema": PolicyWeightsJson.model_json_schema(ref_template="#/components/schemas/{model}")
                },
            }
        }
    },
)
def get_weights(
    zone_id: ZoneId,
    cache: CacheDep,
    _: PrincipalFor(Permission.WEIGHTS),
    format: Annotated[Literal["safetensors", "json"], Query()] = "safetensors",
) -> Response:
    entry = cache.get(zone_id)
    view = policy_view(entry)
    headers = {"X-Policy-Id": view["policy_id"], "X-Policy-Revision": str(view["revision"])}
    if format == "json":
        assert entry.artefact is not None and entry.active is not None
        layout = [
            {"name": n, "offset": s, "shape": list(shape)}
            for n, s, _e, shape in entry.artefact.spec.param_slices()
        ]
        body = {"policy": view, "layout": layout, "theta": entry.active.generated.theta}
        return Response(
            orjson.dumps(body, option=orjson.OPT_SERIALIZE_NUMPY),
            media_type="application/json",
            headers=headers,
        )
    headers["Content-Disposition"] = f'attachment; filename="{zone_id}-{view["policy_id"]}.safetensors"'
    return Response(export_weights(entry), media_type="application/octet-stream", headers=headers)
