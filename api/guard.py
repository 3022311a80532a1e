"""The API's front door: request bodies checked before any route sees them.

Python's ``json`` module accepts what JSON does not (``NaN``, ``Infinity``, ``1e400``
read as infinity), and JSON itself carries text a database cannot store (a lone surrogate
such as ``"\\ud800"``, which no encoding can write; a NUL, which PostgreSQL refuses in
text). Left to the routes, each of those became a 500 somewhere later (writing the run,
answering with it). So every JSON body is read here, at most ``max_body_bytes`` of it
(413 above, from ``Content-Length`` or, for a streamed body, as soon as it grows past the
limit, so a 100 MB body costs no more than the limit), parsed strictly and walked once:
the first offending value is a 422 naming its place in the body, in FastAPI's error shape.
The body then reaches the route unchanged.

A 422 also never echoes a large input back (FastAPI puts each bad value in its answer;
a megabyte of it would be sent back whole): inputs longer than ``ECHO_LIMIT`` characters
as JSON are left out of the error.
"""

from __future__ import annotations

import json
import math
from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any

from fastapi import Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

ECHO_LIMIT = 200
"""Characters of JSON beyond which a bad input is not repeated in a 422."""

MAX_DEPTH = 64
"""Nesting deeper than this in a body is refused: no config goes past three levels, and
a deeper document would only cost the server recursion further on."""


class BodyError(ValueError):
    """A body that is not acceptable JSON: where (``loc`` inside the body) and why."""

    def __init__(self, loc: tuple[str | int, ...], message: str, kind: str) -> None:
        super().__init__(message)
        self.loc = loc
        self.kind = kind


def parse_body(raw: bytes) -> object:
    """``raw`` as strict JSON; raises ``BodyError`` naming the place and the rule."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise BodyError((), f"not UTF-8 at byte {error.start}", "json_invalid") from None
    try:
        value = json.loads(text)  # NaN, Infinity, 1e400 are read here, refused by _walk
    except RecursionError:
        raise BodyError(
            (), f"nested too deep (more than {MAX_DEPTH} levels)", "json_invalid"
        ) from None
    except json.JSONDecodeError as error:
        raise BodyError((), f"invalid JSON: {error.msg} at {error.pos}", "json_invalid") from None
    except ValueError:  # an integer of more digits than Python converts
        raise BodyError(
            (), "an integer has more than 4,300 digits: no field takes one", "int_parsing_size"
        ) from None
    _walk(value)
    return value


def _walk(value: object) -> None:
    """Every string (keys included) valid Unicode without NUL, nesting bounded: one pass
    with an explicit stack, so a deep document cannot exhaust the interpreter's."""
    stack: list[tuple[tuple[str | int, ...], object]] = [((), value)]
    while stack:
        loc, item = stack.pop()
        if len(loc) > MAX_DEPTH:
            raise BodyError(loc[:MAX_DEPTH], f"nested more than {MAX_DEPTH} levels", "json_invalid")
        if isinstance(item, float) and not math.isfinite(item):
            raise BodyError(
                loc,
                "must be a finite number (NaN, Infinity and numbers beyond 1.8e308 are not "
                "JSON numbers)",
                "finite_number",
            )
        if isinstance(item, str):
            _check_text(loc, item)
        elif isinstance(item, dict):
            for key, child in item.items():
                _check_text((*loc, key), key, what="key")
                stack.append(((*loc, key), child))
        elif isinstance(item, list):
            stack.extend(((*loc, i), child) for i, child in enumerate(item))


def _check_text(loc: tuple[str | int, ...], text: str, *, what: str = "text") -> None:
    if "\x00" in text:
        raise BodyError(loc, f"{what} must not contain NUL characters (\\u0000)", "string_nul")
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise BodyError(
            loc,
            f"{what} must be valid Unicode (a lone surrogate such as \\ud800 is not)",
            "string_unicode",
        ) from None


def _error_response(status: int, detail: object) -> JSONResponse:
    return JSONResponse(status_code=status, content={"detail": detail})


class BodyGuard:
    """ASGI middleware: the size limit and the strict JSON check of every request body."""

    def __init__(self, app: ASGIApp, *, max_body_bytes: int) -> None:
        if (
            isinstance(max_body_bytes, bool)
            or not isinstance(max_body_bytes, int)
            or max_body_bytes < 1
        ):
            raise ValueError(f"max_body_bytes: must be a whole number >= 1, got {max_body_bytes!r}")
        self.app = app
        self.max_body_bytes = max_body_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] in ("GET", "HEAD", "OPTIONS"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        declared = headers.get("content-length", "").strip()
        if declared and (not declared.isdigit() or int(declared) > self.max_body_bytes):
            await self._too_large(scope, receive, send)
            return
        chunks: list[bytes] = []
        size = 0
        more = True
        while more:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_body_bytes:
                await self._too_large(scope, receive, send)
                return
            chunks.append(chunk)
            more = message.get("more_body", False)
        body = b"".join(chunks)
        if body and "json" in headers.get("content-type", "json"):
            try:
                parse_body(body)
            except BodyError as error:
                detail = [{"type": error.kind, "loc": ["body", *error.loc], "msg": str(error)}]
                await _error_response(422, detail)(scope, receive, send)
                return
        sent = False

        async def replay() -> Message:
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _too_large(self, scope: Scope, receive: Receive, send: Send) -> None:
        detail = [
            {
                "type": "body_too_large",
                "loc": ["body"],
                "msg": f"the request body is over this server's {self.max_body_bytes:,} bytes "
                "(ROBOFARM_MAX_BODY_BYTES)",
            }
        ]
        response = _error_response(413, detail)
        response.headers["Connection"] = "close"
        await response(scope, receive, send)


async def validation_error(_: Request, error: Exception) -> JSONResponse:
    """FastAPI's 422, without echoing any input longer than ``ECHO_LIMIT`` as JSON."""
    errors = error.errors() if isinstance(error, RequestValidationError) else []
    shown: list[dict[str, Any]] = []
    for item in errors:
        entry = dict(item)
        if "input" in entry:
            try:
                encoded = jsonable_encoder(entry["input"])
                if len(json.dumps(encoded, allow_nan=False)) > ECHO_LIMIT:
                    del entry["input"]
                else:
                    entry["input"] = encoded
            except (TypeError, ValueError):
                del entry["input"]
        if "ctx" in entry:
            ctx = jsonable_encoder(entry["ctx"])
            if len(json.dumps(ctx, default=str)) > ECHO_LIMIT:
                del entry["ctx"]
            else:
                entry["ctx"] = ctx
        shown.append(entry)
    return JSONResponse(status_code=422, content={"detail": shown})
