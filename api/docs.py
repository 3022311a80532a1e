"""``/docs`` (Swagger UI) and ``/redoc`` (ReDoc): the API's reference pages, offline.

FastAPI's own pages load their scripts from a CDN: blank on a farm without internet, and
a third party's script on this origin. Here every script, style sheet and icon comes from
this server, out of the ``fastapi-offline`` package (Swagger UI 5, which reads the
OpenAPI 3.1 schema FastAPI writes, and ReDoc 2), under ``/docs/static/``; a
Content-Security-Policy lets the browser load nothing from anywhere else (and ReDoc's
bundle is served without the one URL of another host it holds, its logo's). URLs are
relative, like the dashboard's, so the pages work behind a path prefix too.

The pages and the schema they show (``/openapi.json``) are reads: open by default, and
behind the token with ``auth_reads`` like every other read (``api.auth``). Their static
files, the package's and no data, stay open like the dashboard's.
"""

from __future__ import annotations

import secrets
from importlib import resources
from typing import Any

from fastapi import APIRouter, Depends, FastAPI
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles

from robofarm.api.auth import authorize

__all__ = ["ASSETS_PATH", "DOCS_PATH", "OPENAPI_PATH", "REDOC_PATH", "install_docs"]

DOCS_PATH = "/docs"
REDOC_PATH = "/redoc"
OPENAPI_PATH = "/openapi.json"
ASSETS_PATH = "/docs/static"
_ASSETS = "docs/static"  # relative to /docs and /redoc alike (both at the root)

_POLICY = (
    "default-src 'none'; script-src 'self' 'nonce-{nonce}'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data:; font-src 'self' data:; connect-src 'self'; worker-src blob:; "
    "base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
)
"""Scripts from this server only, plus the page's one inline script (by its nonce); the
viewers' inline styles; ReDoc's search worker from a blob. Nothing from another host."""


def _page(html: HTMLResponse) -> HTMLResponse:
    """``html`` with a fresh nonce on its inline scripts and the policy naming it."""
    nonce = secrets.token_urlsafe(16)
    body = bytes(html.body).decode("utf-8").replace("<script>", f'<script nonce="{nonce}">')
    return HTMLResponse(
        body,
        headers={
            "Content-Security-Policy": _POLICY.format(nonce=nonce),
            "X-Content-Type-Options": "nosniff",
            "Cache-Control": "no-cache",
        },
    )


REDOC_JS = "redoc.standalone.js"
REDOC_LOGO = b"https://cdn.redoc.ly/redoc/logo-mini.svg"
"""The one file ReDoc 2 always asks another host for: the logo of its menu's "API docs by
Redocly" (there is no option to leave it out)."""
_ASSET_HEADERS = {"X-Content-Type-Options": "nosniff", "Cache-Control": "public, max-age=3600"}


def _without_logo(script: bytes) -> bytes:
    """ReDoc's bundle with its logo's URL an empty ``data:`` picture, which fails to load
    at once, so ReDoc leaves the logo out (its own ``onError``) and the browser asks no
    other host (the page's policy would refuse it anyway, with an error in the console).
    A bundle without that URL is served as it is: tests/api/test_page.py loads ReDoc in
    Chromium and fails on any request to another host."""
    return script.replace(REDOC_LOGO, b"data:,")


def install_docs(app: FastAPI) -> None:
    """Serve the schema, Swagger UI and ReDoc on ``app``, which must have been made with
    ``openapi_url=None, docs_url=None, redoc_url=None`` (this puts all three back)."""
    static = resources.files("fastapi_offline") / "static"
    redoc_js: list[bytes] = []  # read on first use, then kept (1 MB)

    @app.get(f"{ASSETS_PATH}/{REDOC_JS}", include_in_schema=False)
    def redoc_script() -> Response:
        if not redoc_js:
            redoc_js.append(_without_logo((static / REDOC_JS).read_bytes()))
        return Response(
            redoc_js[0], media_type="text/javascript; charset=utf-8", headers=_ASSET_HEADERS
        )

    app.mount(ASSETS_PATH, StaticFiles(directory=str(static)), name="docs-static")
    router = APIRouter(include_in_schema=False, dependencies=[Depends(authorize)])

    @router.get(OPENAPI_PATH)
    def openapi() -> JSONResponse:
        schema: dict[str, Any] = app.openapi()
        return JSONResponse(schema)

    @router.get(DOCS_PATH)
    def swagger_ui() -> HTMLResponse:
        return _page(
            get_swagger_ui_html(
                openapi_url=OPENAPI_PATH.lstrip("/"),
                title=f"{app.title} - Swagger UI",
                swagger_js_url=f"{_ASSETS}/swagger-ui-bundle.js",
                swagger_css_url=f"{_ASSETS}/swagger-ui.css",
                swagger_favicon_url=f"{_ASSETS}/favicon.png",
                # no badge asking swagger.io's validator about the schema
                swagger_ui_parameters={"validatorUrl": None},
            )
        )

    @router.get(REDOC_PATH)
    def redoc() -> HTMLResponse:
        return _page(
            get_redoc_html(
                openapi_url=OPENAPI_PATH.lstrip("/"),
                title=f"{app.title} - ReDoc",
                redoc_js_url=f"{_ASSETS}/{REDOC_JS}",
                redoc_favicon_url=f"{_ASSETS}/favicon.png",
                with_google_fonts=False,
            )
        )

    app.include_router(router)
