"""Family dicts for tests, taken from the plant's spec (tests may import plant; the service may not)."""

from __future__ import annotations

from typing import Any


def family_dict(name: str) -> dict[str, Any]:
    from plant.spec import get_family

    return get_family(name).as_dict()
