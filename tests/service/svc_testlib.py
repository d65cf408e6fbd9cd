"""Family dicts for tests, taken from the plant's spec (tests may import plant; the service may not)."""

from __future__ import annotations

from typing import Any

import httpx


def family_dict(name: str) -> dict[str, Any]:
    from plant.spec import get_family

    return get_family(name).as_dict()


def obs_a(**override: float | None) -> dict[str, float | None]:
    """A plausible family-a observation (physical units)."""
    obs: dict[str, float | None] = {
        "zone_air_temperature": 24.0,
        "supply_air_temperature": 18.0,
        "it_power": 90.0,
        "workload_utilisation": 0.5,
        "workload_next": 0.5,
        "outdoor_dry_bulb": 25.0,
        "outdoor_wet_bulb": 20.0,
        "time_of_day_sin": 0.0,
        "time_of_day_cos": 1.0,
    }
    obs.update(override)
    return obs


def make_zone(client: httpx.Client, zone_id: str, family: str = "a", **spec: object) -> dict:
    body: dict = {"family": family}
    if spec or family:
        psi = {"temperature_setpoint": 24.0}
        if family == "c":
            psi["humidity_setpoint"] = 55.0
        body["spec"] = {"mu": {"server_units": 120.0}, "psi": psi, "reason": "test", **spec}
    r = client.put(f"/v1/zones/{zone_id}", json=body)
    assert r.status_code in (200, 201), r.text
    return r.json()


def postgres_url() -> str:
    """A fresh schema on DCOPILOT_TEST_DATABASE_URL, or skip with the reason."""
    import os
    import uuid

    import pytest
    from sqlalchemy import create_engine, text

    url = os.environ.get("DCOPILOT_TEST_DATABASE_URL")
    if not url:
        pytest.skip(
            "DCOPILOT_TEST_DATABASE_URL is not set (e.g. postgresql+psycopg://postgres@127.0.0.1:5432/test)"
        )
    schema = "svc_" + uuid.uuid4().hex[:10]
    try:
        engine = create_engine(url)
        with engine.begin() as conn:
            conn.execute(text(f"CREATE SCHEMA {schema}"))
        engine.dispose()
    except Exception as exc:
        pytest.skip(f"PostgreSQL at DCOPILOT_TEST_DATABASE_URL is unreachable: {type(exc).__name__}: {exc}")
    sep = "&" if "?" in url else "?"
    return f"{url}{sep}options=-csearch_path%3D{schema}"
