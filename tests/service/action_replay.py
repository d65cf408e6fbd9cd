"""A recorded control-step sequence for the action path's regression test (and its profiling).

:func:`scenario` builds 200 steps over 4 zones of family ``a`` (the committed ``models/a`` artefact): a
zone drifting through its band, one pushed hot past the hand-off margin and back (hand-off, dwell,
return), one with failed / out-of-range / non-finite readings and a stale timestamp, one whose policy
takes it out of band every time it serves (a hand-off, the dwell, again) until it is distrusted after
``distrust_min_steps`` and retried on probation; with meters on some steps. :func:`decisions` serves them in-process through
:meth:`ActionService.act` and keeps every decision field (setpoints, safety verdicts, SLA, derived).

    PYTHONPATH=$PWD .venv/bin/python tests/service/action_replay.py --record   # rewrite the fixture
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = Path(__file__).parent / "data" / "action_replay.json"
T0 = 1_800_000_000.0
STEP = 900.0
ZONES = ("drift", "hot", "faults", "distrust")
# envelope_return_fraction 0: the envelope as recorded (before it pulled a zone past its margin back; that
# behaviour has its own test, test_svc_safety.py::test_envelope_pulls_a_zone_past_its_margin_back)
# distrust decided after 30 steps and a probation 2 h later, so that the 50 steps show both; a share of 0.6
# keeps the drifting zone trusted (its policy leaves the band by up to 0.1 C on half its steps, which the
# distrust guard counts) and distrusts the bad one (100 %)
SETTINGS = {
    "staleness_clock": "zone",
    "actions_on_invalid": "fallback",
    "envelope_return_fraction": 0.0,
    "distrust_min_steps": 30,
    "distrust_probation_after_s": 7200.0,
    "distrust_share": 0.6,
}
BAD_CYCLE = 9  # out of band past the immediate margin, then the hand-off's 8-step dwell in band


def _obs(k: int, temp: float, supply: float) -> dict[str, float | None]:
    return {
        "zone_air_temperature": temp,
        "supply_air_temperature": supply,
        "it_power": 90.0 + 20.0 * math.sin(k / 7),
        "workload_utilisation": 0.5 + 0.3 * math.sin(k / 7),
        "outdoor_dry_bulb": 25.0 + 5.0 * math.sin(k / 13),
        "outdoor_wet_bulb": 19.0 + 3.0 * math.sin(k / 13),
    }


def scenario() -> list[tuple[str, dict[str, Any]]]:
    """(zone, ActionRequest body) for 200 steps, the zones interleaved step by step."""
    out: list[tuple[str, dict[str, Any]]] = []
    for k in range(50):
        t = T0 + STEP * k
        drift = _obs(k, 24.0 + 1.1 * math.sin(k / 5), 17.5 + math.sin(k / 9))
        out.append(("drift", {"timestamp": t, "observation": drift, "meters": {"hvac_power": 30.0 + k}}))
        hot_t = 24.0 + (2.5 if 10 <= k < 18 else 0.4 * math.cos(k / 3))
        hot = _obs(k, hot_t, 18.0 + 0.5 * math.cos(k / 4))
        hot["time_of_day_sin"], hot["time_of_day_cos"] = 0.5, math.sqrt(0.75)  # sent values win
        out.append(
            ("hot", {"timestamp": t, "observation": hot, "meters": {"water": 2.0, "hvac_power": 25.0}})
        )
        faults = _obs(k, 23.8 + 0.3 * math.sin(k), 18.2)
        if k % 9 == 3:
            faults["zone_air_temperature"] = None
        if k % 11 == 5:
            faults["it_power"] = 900.0  # out of range (W sent as kW)
        if k % 13 == 7:
            faults["outdoor_dry_bulb"] = float("nan")
        body: dict[str, Any] = {"timestamp": t - (4000.0 if k in (20, 21) else 0.0), "observation": faults}
        if k % 17 == 4:
            body["observation"] = {**faults, "zone_air_temperature": 75.0}
            body["units"] = {"zone_air_temperature": "F"}
        out.append(("faults", body))
        bad = 25.6 if k % BAD_CYCLE == 1 else 24.2  # the step after each one the policy served
        out.append(("distrust", {"timestamp": t, "observation": _obs(k, bad, 16.0)}))
    return out


@contextmanager
def action_service() -> Iterator[Any]:
    """The service's :class:`ActionService` of a started app (SQLite, committed models, the 4 zones)."""
    from fastapi.testclient import TestClient

    from service.app import create_app
    from service.settings import Settings

    with tempfile.TemporaryDirectory() as d:
        settings = Settings(
            database_url=f"sqlite:///{Path(d) / 'replay.db'}",
            models_dir=ROOT / "models",
            auth_disabled=True,
            **SETTINGS,  # type: ignore[arg-type]
        )
        with TestClient(create_app(settings)) as client:
            spec = {"mu": {"server_units": 120}, "psi": {"temperature_setpoint": 24}, "reason": "replay"}
            for z in ZONES:
                client.put(f"/v1/zones/{z}", json={"family": "a", "spec": spec}).raise_for_status()
            yield client.app.state.actions  # type: ignore[attr-defined]


def decisions(actions: Any) -> list[dict[str, Any]]:
    """Serve the scenario; each step's response without its timing (``compute_us``)."""
    from service.actions.schemas import ActionRequest

    out = []
    for zone, body in scenario():
        res = actions.act(zone, ActionRequest.model_validate(body))
        out.append({k: v for k, v in res.items() if k != "compute_us"})
    return out


def canonical(x: Any) -> Any:
    """JSON-comparable: NaN/inf as strings (the fixture is plain JSON)."""
    return json.loads(json.dumps(x, allow_nan=True).replace("NaN", '"NaN"').replace("Infinity", '"Inf"'))


if __name__ == "__main__":
    if "--record" not in sys.argv:
        raise SystemExit(__doc__)
    with action_service() as svc:
        got = canonical(decisions(svc))
    FIXTURE.write_text(json.dumps(got, indent=0, sort_keys=True) + "\n")
    modes = [r["mode"] for r in got]
    print(f"recorded {len(got)} steps to {FIXTURE}: {modes.count('fallback')} fallback")
