"""``/``: the dashboard, one static page that draws the runs from the JSON endpoints.

The page is plain HTML, CSS and JavaScript shipped in the package (``api/static``): no
build step, and nothing loaded from another host, since the machines a farm runs on may
have no internet. It reads only what any client reads (``/runs`` and below), so it never
shows anything the API does not, and it stays out of the OpenAPI schema, which documents
the JSON API.
"""

from __future__ import annotations

from importlib import resources

from fastapi import APIRouter, HTTPException, status
from fastapi.responses import HTMLResponse, Response

router = APIRouter(tags=["dashboard"], include_in_schema=False)

ASSETS = {
    "dashboard.css": "text/css; charset=utf-8",
    "dashboard.js": "text/javascript; charset=utf-8",
    "robot.js": "text/javascript; charset=utf-8",
    "util.js": "text/javascript; charset=utf-8",
    "media.js": "text/javascript; charset=utf-8",
}
"""The files under ``/static/``: only these names are served, so no path reaches outside.
``dashboard.js`` is the page's module; it imports the other scripts (relative imports,
which the CSP's ``script-src 'self'`` allows)."""

POLICY = (
    "default-src 'none'; script-src 'self'; style-src 'self'; connect-src 'self'; "
    "img-src 'self' data: blob:; media-src 'self' blob:; base-uri 'none'; form-action 'none'; "
    "frame-ancestors 'none'"
)
"""The browser itself refuses anything from another origin and any inline script, so a
run's name can never run as code and the page cannot come to depend on the internet.
``blob:`` pictures and videos are the robots' media, which the page fetches itself (with
the token, which an ``<img>`` cannot send) and shows from object URLs."""

_HEADERS = {
    "Content-Security-Policy": POLICY,
    "X-Content-Type-Options": "nosniff",
    "Cache-Control": "no-cache",  # revalidate: an upgraded server serves its own page at once
}


def _read(name: str) -> str:
    """Read per request (they are small), so an edited file shows on the next reload."""
    return (resources.files("robofarm.api") / "static" / name).read_text(encoding="utf-8")


@router.get("/")
def dashboard() -> HTMLResponse:
    return HTMLResponse(_read("dashboard.html"), headers=_HEADERS)


@router.get("/static/{name}")
def asset(name: str) -> Response:
    media_type = ASSETS.get(name)
    if media_type is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, detail=f"static/{name}: no such file")
    return Response(_read(name), media_type=media_type, headers=_HEADERS)
