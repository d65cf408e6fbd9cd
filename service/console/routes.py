"""Serves the operator console at /console and Swagger UI at /docs from assets shipped in the package.

No CDN: an air-gapped OT network gets the same pages. The console is static HTML/JS that signs in with an
API key and calls the REST API like any client; the pages themselves carry no data and need no key.
"""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles

STATIC = Path(__file__).resolve().parent / "static"
STATIC_URL = "/console/static"
SWAGGER_UI = f"{STATIC_URL}/vendor/swagger-ui"

router = APIRouter(include_in_schema=False)


# The console loads nothing but its own files and talks to nothing but this service.
CONSOLE_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; connect-src 'self'; "
    "frame-ancestors 'none'; base-uri 'none'; form-action 'none'"
)


@router.get("/console")
async def console_page() -> FileResponse:
    headers = {
        "Cache-Control": "no-cache",
        "Content-Security-Policy": CONSOLE_CSP,
        "Referrer-Policy": "no-referrer",
    }
    return FileResponse(STATIC / "index.html", media_type="text/html", headers=headers)


@router.get("/console/")
async def console_slash() -> RedirectResponse:
    return RedirectResponse("/console")


@router.get("/docs")
async def swagger_page() -> HTMLResponse:
    return get_swagger_ui_html(
        openapi_url="/openapi.json",
        title="DCoPilot service - API",
        swagger_js_url=f"{SWAGGER_UI}/swagger-ui-bundle.js",
        swagger_css_url=f"{SWAGGER_UI}/swagger-ui.css",
        swagger_favicon_url=f"{SWAGGER_UI}/favicon-32x32.png",
        # no call-out to the public validator service
        swagger_ui_parameters={"validatorUrl": None, "persistAuthorization": True},
    )


def install_console(app: FastAPI) -> None:
    """Mount the packaged assets and the /console and /docs pages (FastAPI's CDN docs must be off)."""
    app.mount(STATIC_URL, StaticFiles(directory=STATIC), name="console-static")
    app.include_router(router)
