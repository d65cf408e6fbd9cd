"""Serves the operator console at /console and Swagger UI at /docs from assets shipped in the package.

No CDN: an air-gapped OT network gets the same pages. The console is static HTML/JS that signs in with an
API key and calls the REST API like any client; the pages themselves carry no data and need no key.
Both pages (and every packaged file, ``/console/static/index.html`` included) carry a CSP that allows
only this service's own files, and may not be framed (``frame-ancestors 'none'``, ``X-Frame-Options``).
"""

from __future__ import annotations

from html import escape
from pathlib import Path
from typing import Any

from fastapi import APIRouter, FastAPI
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles
from starlette.responses import Response

STATIC = Path(__file__).resolve().parent / "static"
STATIC_URL = "/console/static"
SWAGGER_UI = f"{STATIC_URL}/vendor/swagger-ui"

router = APIRouter(include_in_schema=False)


# The console loads nothing but its own files and talks to nothing but this service.
CONSOLE_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; connect-src 'self'; "
    "frame-ancestors 'none'; base-uri 'none'; form-action 'none'; object-src 'none'"
)
# Swagger UI: the packaged bundle and its init file (no inline script); its SVG icons are data: URLs.
DOCS_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; connect-src 'self'; "
    "frame-ancestors 'none'; base-uri 'none'; form-action 'self'; object-src 'none'"
)


def page_headers(csp: str) -> dict[str, str]:
    """Headers of a page: its CSP, no framing, no referrer, revalidated on each load."""
    return {
        "Cache-Control": "no-cache",
        "Content-Security-Policy": csp,
        "X-Frame-Options": "DENY",
        "Referrer-Policy": "no-referrer",
    }


class PackagedFiles(StaticFiles):
    """The packaged assets, each with the console's CSP and no framing (``index.html`` opened directly
    is the console page)."""

    def file_response(self, *args: Any, **kwargs: Any) -> Response:
        response = super().file_response(*args, **kwargs)
        response.headers.update(page_headers(CONSOLE_CSP))
        return response


@router.get("/console")
async def console_page() -> FileResponse:
    return FileResponse(STATIC / "index.html", media_type="text/html", headers=page_headers(CONSOLE_CSP))


@router.get("/console/")
async def console_slash() -> RedirectResponse:
    return RedirectResponse("/console")


DOCS_HTML = f"""<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1.0">
<link type="text/css" rel="stylesheet" href="{SWAGGER_UI}/swagger-ui.css">
<link rel="icon" href="{SWAGGER_UI}/favicon-32x32.png">
<title>{escape("DCoPilot service - API")}</title>
</head>
<body>
<div id="swagger-ui"></div>
<script src="{SWAGGER_UI}/swagger-ui-bundle.js"></script>
<script src="{STATIC_URL}/swagger-init.js"></script>
</body>
</html>
"""


@router.get("/docs")
async def swagger_page() -> HTMLResponse:
    """Swagger UI; its settings (persistAuthorization off, no validator) are in ``swagger-init.js``."""
    return HTMLResponse(DOCS_HTML, headers=page_headers(DOCS_CSP))


def install_console(app: FastAPI) -> None:
    """Mount the packaged assets and the /console and /docs pages (FastAPI's CDN docs must be off)."""
    app.mount(STATIC_URL, PackagedFiles(directory=STATIC), name="console-static")
    app.include_router(router)
