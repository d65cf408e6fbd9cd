"""The FastAPI app factory. The lifespan opens the engine (and migrates), loads the artefacts, restores
every zone's active policy and starts the step recorder."""

from __future__ import annotations

import logging
import time
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service import interpreter
from service.actions.fast_path import ControlFastPath
from service.actions.history_routes import router as history_router
from service.actions.priority import Foreground
from service.actions.recorder import StepRecorder
from service.actions.routes import router as actions_router
from service.actions.service import ActionService
from service.auth import Authenticator, Principal
from service.console.routes import install_console
from service.db.engine import is_sqlite, make_engine, make_session_factory
from service.db.migrate import upgrade
from service.db.monitor import DatabaseMonitor
from service.db.write_gate import WriteGate
from service.errors import install_error_handler
from service.families.routes import router as families_router
from service.families.service import ArtefactRegistry
from service.health.routes import router as health_router
from service.keys.routes import router as keys_router
from service.metrics import ServiceMetrics
from service.middleware import RequestGuard, SecurityHeaders
from service.policies.cache import PolicyCache
from service.policies.routes import router as policies_router
from service.policies.service import WeightsStore
from service.settings import Settings
from service.specs.revision_routes import router as spec_revisions_router
from service.specs.routes import router as specs_router
from service.specs.service import SpecService
from service.telemetry.routes import router as telemetry_router
from service.telemetry.service import TelemetryService
from service.zones.routes import router as zones_router
from service.zones.service import ZoneService
from service.zones.staleness import seed_last_steps

log = logging.getLogger("dcopilot.service")
VERSION = "0.1.0"


class HttpMetrics:
    """Pure-ASGI middleware: request count and latency by route template (bounded labels)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        t0 = time.perf_counter()
        status = [500]

        async def send_wrapper(message: Message) -> None:
            if message["type"] == "http.response.start":
                status[0] = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        finally:
            route = scope.get("route")
            template = getattr(route, "path", None) or "unmatched"
            metrics: ServiceMetrics = scope["app"].state.metrics
            metrics.child(metrics.http_requests, template, scope["method"], str(status[0])).inc()
            metrics.child(metrics.http_latency, template).observe(time.perf_counter() - t0)


class ServiceApp(FastAPI):
    """The FastAPI app with the control path's front door (:mod:`service.actions.fast_path`) outermost."""

    def build_middleware_stack(self) -> ASGIApp:
        return ControlFastPath(super().build_middleware_stack(), self)


def _startup(app: FastAPI, settings: Settings) -> None:
    if settings.migrate_on_startup:  # its own engine: a migration may outlast the statement timeout
        migration_engine = make_engine(settings.database_url, settings.db_connect_timeout_s, 600.0)
        upgrade(migration_engine)
        migration_engine.dispose()
    engine = make_engine(
        settings.database_url, settings.db_connect_timeout_s, settings.db_statement_timeout_s
    )
    sessions = make_session_factory(engine)
    metrics = ServiceMetrics(settings.max_zone_labels, settings.zone_stale_after_s)
    registry = ArtefactRegistry.from_dir(
        settings.models_dir, settings.artefact_pins, settings.artefact_verify == "pinned"
    )
    if settings.artefact_verify == "off":
        log.warning("DCOPILOT_ARTEFACT_VERIFY=off: artefacts are served without authentication")
    for fam, art in registry.artefacts.items():
        metrics.artefacts.labels(fam, art.artefact_version, art.version_hash[:12]).set(1)
    metrics.artefact_errors.set(len(registry.errors))
    for folder, reason in registry.reasons.items():
        metrics.artefact_refused.labels(folder, reason).set(1)
    cache = PolicyCache(engine, sessions, registry, metrics, settings.policy_cache_ttl_s)
    restored = cache.warm()
    seed_last_steps(metrics, sessions, cache)
    gate = WriteGate(engine, settings.db_statement_timeout_s) if is_sqlite(settings.database_url) else None
    recorder = StepRecorder(
        engine, metrics, settings.step_flush_interval_s, settings.step_queue_max, Foreground(), gate
    )
    recorder.start()
    monitor = DatabaseMonitor(
        engine, metrics, min(settings.db_probe_interval_s, settings.policy_cache_ttl_s or 1.0),
        settings.db_hung_after_s,
    )  # fmt: skip
    monitor.add_job(cache.refresh_versions)
    monitor.probe_once()
    monitor.start()
    metrics.db_up.set_function(lambda: 1.0 if monitor.ok else 0.0)
    cache.db_ok = lambda: monitor.ok
    app.state.db_monitor = monitor
    app.state.engine, app.state.sessions, app.state.metrics = engine, sessions, metrics
    app.state.registry, app.state.cache, app.state.recorder = registry, cache, recorder
    app.state.weights = WeightsStore()
    app.state.actions = ActionService(cache, settings, metrics, recorder)
    app.state.specs = specs = SpecService(registry, cache, metrics)
    app.state.zones = ZoneService(specs, cache, settings.zone_stale_after_s)
    app.state.telemetry = TelemetryService(specs, metrics, settings, recorder.recent, cache)
    app.state.authenticator = Authenticator(sessions, settings.env_keys, settings.auth_cache_ttl_s)
    app.state.authenticator.db_ok = lambda: monitor.ok
    log.info("ready: families %s, %d zones restored", sorted(registry.artefacts), restored)


def _authenticate(app: FastAPI) -> Callable[[str], Principal | None]:
    return lambda key: app.state.authenticator.authenticate(key)


def _cached_principal(app: FastAPI) -> Callable[[str], Principal | None]:
    return lambda key: app.state.authenticator.cached(key)


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        _startup(app, settings)
        tuned = interpreter.tune(settings.gc_freeze, settings.gc_young_threshold, settings.switch_interval_s)
        try:
            yield
        finally:
            interpreter.release(tuned)
            app.state.db_monitor.stop()
            app.state.recorder.stop()
            app.state.engine.dispose()

    app = ServiceApp(
        title="DCoPilot service",
        version=VERSION,
        summary="Spec-driven data-center cooling control: spec registry, millisecond policy generation, "
        "actions every control step, safety layer, Prometheus metrics.",
        lifespan=lifespan,
        docs_url=None,  # served from packaged assets by service.console (works offline)
        redoc_url=None,
    )
    app.state.settings = settings
    install_error_handler(app)
    app.add_middleware(
        RequestGuard,
        max_body_bytes=settings.max_body_bytes,
        authenticate=None if settings.auth_disabled else _authenticate(app),
        cached_principal=None if settings.auth_disabled else _cached_principal(app),
    )
    app.add_middleware(HttpMetrics)  # counts the guard's refusals too
    app.add_middleware(SecurityHeaders)  # outermost: on every response, the guard's refusals included
    for router in (  # the control path first: routing tries routes in this order
        actions_router,
        health_router,
        families_router,
        zones_router,
        specs_router,
        spec_revisions_router,
        telemetry_router,
        history_router,
        policies_router,
        keys_router,
    ):
        app.include_router(router)
    install_console(app)
    return app


def openapi_document(app: FastAPI | None = None) -> dict[str, Any]:
    """The OpenAPI document without starting the app (no database, no artefacts needed)."""
    return (app or create_app(Settings())).openapi()
