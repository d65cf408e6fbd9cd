"""REST client of the DCoPilot service, as a BMS integrator writes one: keys per role, retries, backoff.

Connection errors, timeouts and 502/503/504 are retried with exponential backoff (capped) until
`retry_for_s` has passed; any other 4xx/5xx raises `ServiceError` carrying the service's error body.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import httpx

log = logging.getLogger("plant.bms")
RETRY_STATUS = (502, 503, 504)


class ServiceError(RuntimeError):
    """The service answered with an error that retrying will not fix."""

    def __init__(self, status: int, body: Any, what: str) -> None:
        self.status, self.body = status, body
        msg = body.get("message", body) if isinstance(body, dict) else body
        super().__init__(f"{what}: HTTP {status}: {msg}")


@dataclass
class RetryStats:
    retries: int = 0
    outage_s: float = 0.0


class ServiceClient:
    """Thin typed wrapper over the REST contract (paths as in openapi.yaml)."""

    def __init__(
        self,
        base_url: str,
        operator_key: str | None = None,
        integrator_key: str | None = None,
        timeout_s: float = 10.0,
        retry_for_s: float = 120.0,
        backoff_max_s: float = 2.0,
    ) -> None:
        self.base_url = base_url.rstrip("/")
        self.keys = {"operator": operator_key, "integrator": integrator_key}
        self.http = httpx.Client(base_url=self.base_url, timeout=timeout_s)
        self.retry_for_s = retry_for_s
        self.backoff_max_s = backoff_max_s
        self.stats = RetryStats()

    def close(self) -> None:
        self.http.close()

    # --- transport ----------------------------------------------------------------------------------------
    def _request(self, method: str, path: str, role: str | None, json: Any = None) -> Any:
        key = self.keys.get(role) if role else None
        headers = {"X-API-Key": key} if key else {}
        start = time.monotonic()
        delay, attempts = 0.05, 0
        while True:
            try:
                resp = self.http.request(method, path, json=json, headers=headers)
            except httpx.TransportError as exc:
                problem = f"{type(exc).__name__}: {exc}"
            else:
                if resp.status_code not in RETRY_STATUS:
                    if resp.status_code >= 400:
                        try:
                            body = resp.json()
                        except ValueError:
                            body = resp.text
                        raise ServiceError(resp.status_code, body, f"{method} {path}")
                    if attempts:
                        waited = time.monotonic() - start
                        self.stats.outage_s += waited
                        log.info("service reachable again after %.1f s (%s %s)", waited, method, path)
                    return resp.json() if resp.content else None
                problem = f"HTTP {resp.status_code}"
            elapsed = time.monotonic() - start
            if elapsed > self.retry_for_s:
                raise ConnectionError(f"{method} {path}: service unreachable for {elapsed:.0f} s ({problem})")
            if not attempts:
                log.warning("%s %s failed (%s); retrying with backoff", method, path, problem)
            attempts += 1
            self.stats.retries += 1
            time.sleep(delay)
            delay = min(delay * 2.0, self.backoff_max_s)

    # --- endpoints ----------------------------------------------------------------------------------------
    def ready(self) -> bool:
        try:
            return self.http.get("/readyz").status_code == 200
        except httpx.TransportError:
            return False

    def families(self) -> dict[str, Any]:
        """`GET /v1/families`: the loaded artefacts (version, hash, schema)."""
        return self._request("GET", "/v1/families", "operator" if self.keys["operator"] else "integrator")

    def put_zone(
        self,
        zone_id: str,
        family: str,
        mu: Mapping[str, float],
        psi: Mapping[str, float],
        auto_mu: bool = True,
        integration: str = "direct",
    ) -> dict[str, Any]:
        """Create or update the zone with its spec; ``integration``: direct | supervisory (its wiring)."""
        body = {
            "family": family,
            "title": f"{zone_id} (emulated)",
            "auto_mu": auto_mu,
            "integration": integration,
            "spec": {"mu": dict(mu), "psi": dict(psi), "reason": "commissioning"},
        }
        return self._request("PUT", f"/v1/zones/{zone_id}", "operator", body)

    def get_zone(self, zone_id: str) -> dict[str, Any]:
        return self._request("GET", f"/v1/zones/{zone_id}", "operator")

    def post_spec(
        self,
        zone_id: str,
        psi: Mapping[str, float] | None = None,
        mu: Mapping[str, float] | None = None,
        *,
        reason: str,
    ) -> dict[str, Any]:
        """Post a spec; the service requires a non-blank reason (kept with who and when)."""
        body: dict[str, Any] = {"reason": reason}
        if psi is not None:
            body["psi"] = dict(psi)
        if mu is not None:
            body["mu"] = dict(mu)
        return self._request("POST", f"/v1/zones/{zone_id}/specs", "operator", body)

    def post_telemetry(
        self, zone_id: str, timestamp: float, it_power: float, utilisation: float, extra: Mapping[str, float]
    ) -> dict[str, Any]:
        sample: dict[str, Any] = {
            "timestamp": timestamp,
            "it_power": it_power,
            "workload_utilisation": utilisation,
        }
        if extra:
            sample["extra"] = dict(extra)
        return self._request("POST", f"/v1/zones/{zone_id}/telemetry", "integrator", {"samples": [sample]})

    def post_action(
        self,
        zone_id: str,
        timestamp: float,
        observation: Mapping[str, float | None],
        meters: Mapping[str, float] | None = None,
    ) -> dict[str, Any]:
        """The control step; a failed sensor is sent as null and the service's safety layer falls back."""
        body: dict[str, Any] = {
            "timestamp": timestamp,
            "observation": dict(observation),
            "on_invalid": "fallback",
        }
        if meters:
            body["meters"] = dict(meters)
        return self._request("POST", f"/v1/zones/{zone_id}/actions", "integrator", body)
