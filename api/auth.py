"""Bearer-token authentication: a shared farm's API needs a token to change anything.

``create_app(api_token=...)`` keeps the token in the app's state; ``authorize``, a
dependency of every JSON router but the page's and ``/health``'s, checks it. Without a
token (a server on loopback, as before) every request passes. With one, every mutating
request (anything but GET, HEAD, OPTIONS) needs ``Authorization: Bearer <token>``, and so
does every read when ``auth_reads`` is on; otherwise 401 with ``WWW-Authenticate: Bearer``.
The dashboard's HTML and static files stay open so the page can load and ask for it.
"""

from __future__ import annotations

import hmac
from typing import Any

from fastapi import HTTPException, Request, status

READ_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})

UNAUTHORIZED: dict[int | str, dict[str, Any]] = {
    401: {"description": "no or a wrong bearer token (`Authorization: Bearer ...`)"}
}


def authorize(request: Request) -> None:
    """Pass, or raise 401 for a request that needs the token and lacks it."""
    token: str | None = request.app.state.api_token
    if token is None:
        return
    if request.method in READ_METHODS and not request.app.state.auth_reads:
        return
    scheme, _, given = request.headers.get("authorization", "").partition(" ")
    if scheme.lower() != "bearer" or not hmac.compare_digest(
        given.strip().encode("utf-8", "surrogateescape"), token.encode("utf-8")
    ):
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            detail="this server needs its API token: send `Authorization: Bearer <token>`",
            headers={"WWW-Authenticate": "Bearer"},
        )
