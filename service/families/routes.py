from __future__ import annotations

from fastapi import APIRouter

from service.auth import Permission
from service.deps import PrincipalFor, RegistryDep
from service.families.schemas import FamilyList, FamilyOut
from service.families.service import family_view
from service.schemas import ERROR_RESPONSES

router = APIRouter(prefix="/v1/families", tags=["families"], responses=ERROR_RESPONSES)


@router.get("", response_model=FamilyList, summary="Loaded artefacts: schema and trained envelope")
def list_families(registry: RegistryDep, _: PrincipalFor(Permission.READ)) -> dict:
    return {
        "families": [family_view(a) for _, a in sorted(registry.artefacts.items())],
        "errors": registry.errors,
    }


@router.get("/{family}", response_model=FamilyOut, summary="One family's observation/action schema")
def get_family(family: str, registry: RegistryDep, _: PrincipalFor(Permission.READ)) -> dict:
    return family_view(registry.get(family))
