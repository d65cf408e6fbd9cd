from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Path, Query
from fastapi.responses import Response

from service.deps import ReadPrincipal, RegistryDep, SessionDep, WeightsDep, WeightsPrincipal
from service.policies import service
from service.policies.schemas import Normalisation, PolicyOut, PolicyWeightsJson
from service.schemas import ERROR_RESPONSES

router = APIRouter(prefix="/v1/policies", tags=["policies"], responses=ERROR_RESPONSES)
_JSON_SCHEMA = PolicyWeightsJson.model_json_schema(ref_template="#/components/schemas/{model}")
_JSON_SCHEMA.pop("$defs", None)
_JSON_SCHEMA["properties"]["normalisation"] = Normalisation.model_json_schema()  # inline: not a component
PolicyId = Annotated[str, Path(min_length=1, max_length=32, pattern=r"^pol_[0-9a-f]{24}$")]


@router.get("/{policy_id}", response_model=PolicyOut, summary="A generated policy's metadata")
def get_policy(
    policy_id: PolicyId, session: SessionDep, registry: RegistryDep, _: ReadPrincipal
) -> PolicyOut:
    return service.get_policy(session, registry, policy_id)


@router.get(
    "/{policy_id}/weights",
    summary="Download the policy's weights for edge deployment",
    description="format=safetensors (default): one float32 tensor per main-policy layer (l0.weight, "
    "l0.bias, …, mu.weight, mu.bias, log_std) and header metadata 'format', 'policy', 'observations', "
    "'actions', 'normalisation' (JSON strings) and 'action_mapping'. format=json: the same metadata with the "
    "flat theta and its layout. Run it as: obs_n = (obs - obs_mean) / obs_std; h = tanh(W h + b) per "
    "hidden layer; mean = mu.weight h + mu.bias; then the action mapping. The observation order is the "
    "metadata's 'observations' list (as in GET /v1/families/{family}); the derived inputs (time of day in the "
    "zone's time zone, workload_next, previous_<action>: the setpoints applied during the last step) must be "
    "computed by the edge device. Running the weights at the edge "
    "bypasses the service's safety layer (clamps, rate limits, sensor and SLA fallback, distrust): the BMS "
    "must bound and supervise the outputs itself.",
    responses={
        200: {
            "content": {
                "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
                "application/json": {"schema": _JSON_SCHEMA},
            }
        }
    },
)
def get_weights(
    policy_id: PolicyId,
    session: SessionDep,
    registry: RegistryDep,
    weights: WeightsDep,
    _: WeightsPrincipal,
    format: Annotated[Literal["safetensors", "json"], Query()] = "safetensors",
) -> Response:
    body, media = service.export_weights(session, registry, weights, policy_id, format)
    headers = {"X-Policy-Id": policy_id}
    if format == "safetensors":
        headers["Content-Disposition"] = f'attachment; filename="{policy_id}.safetensors"'
    return Response(body, media_type=media, headers=headers)
