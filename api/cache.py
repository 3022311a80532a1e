"""Finished runs' answers kept in memory: a finished run's rows never change.

Once a run is ``finished`` and its coordinator let go of it (no lease owner), nothing
writes to it any more: its progress, generations, best robots, robot listings, robots and
learning curves are final. ``FinishedRunCache`` (pure ASGI, in front of the routes) keeps
each such ``GET``'s 200 answer, byte for byte what the route sent, and answers it again
with no route, session or serialisation: only the run's row is read, to check that the
run is still there and unchanged (status, ``updated_at``, lease), in one small query. A
deleted run is therefore a 404 at once, and anything that writes the run's row (a resume,
a status change) drops its answers. Answers carry an ``ETag``; a client sending it back
in ``If-None-Match`` gets a 304 without a body.

A hand edit of a finished run's robots, samples or statistics under a running server is
the one change this does not see (the run's row is untouched): restart the server, or
create the app with ``cache_finished=False`` (the default of ``create_app``; ``robofarm
serve`` turns it on). Media (pictures, videos) have their own cache and are not kept here.
"""

from __future__ import annotations

import asyncio
import hashlib
import hmac
import re
import threading
import time
from collections import OrderedDict
from collections.abc import Awaitable, Callable, MutableMapping
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import anyio
import anyio.to_thread
from sqlalchemy import Engine, select
from sqlalchemy.exc import SQLAlchemyError

from robofarm import db
from robofarm.api.deps import MAX_ID

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

CACHED_PATH = re.compile(
    r"^/runs/([1-9][0-9]{0,9})(?:/generations|/best|/robots(?:/[0-9]{1,10})?(?:/samples)?)?$"
)
"""The JSON reads of one run (not media, not ``/mjcf``'s download, not ``/cancel``)."""

LIVE_RECHECK_SECONDS = 1.0
"""A run seen not finished is not looked up again for this long: its answers pass
straight to the routes (a run that finishes meanwhile is cached a little later)."""

Version = tuple[str, datetime | None, str | None]
"""What a run's row says about change: status, ``updated_at``, lease owner."""


@dataclass(frozen=True, slots=True)
class _Entry:
    version: Version
    etag: bytes
    headers: list[tuple[bytes, bytes]]
    body: bytes


def run_version(engine: Engine) -> Callable[[int], Version | None]:
    """The version of a run by id (None: no such run), one small query on ``engine``."""
    run = db.Run

    def version(run_id: int) -> Version | None:
        statement = select(run.status, run.updated_at, run.lease_owner).where(run.id == run_id)
        with engine.connect() as connection:
            row = connection.execute(statement).one_or_none()
        return None if row is None else (str(row[0]), row[1], row[2])

    return version


def final(version: Version | None) -> bool:
    """A finished run no coordinator holds: nothing writes to it any more."""
    return version is not None and version[0] == "finished" and version[2] is None


class _Checks:
    """A run's version read in a worker thread, one read at a time per run, shared by
    every request that arrived before that read started: 20 clients asking about one run
    cost one query and one thread hop per round, not 20, and no answer rests on a read
    older than its request."""

    def __init__(self, read: Callable[[int], Version | None]) -> None:
        self._read = read
        self._queued: dict[int, asyncio.Future[Version | None]] = {}
        self._running: set[int] = set()
        self._tasks: set[asyncio.Future[None]] = set()
        self._limiter = anyio.CapacityLimiter(4)

    async def version(self, run_id: int) -> Version | None:
        slot = self._queued.get(run_id)
        if slot is None:
            slot = asyncio.get_running_loop().create_future()
            self._queued[run_id] = slot
            if run_id not in self._running:
                self._running.add(run_id)
                task = asyncio.ensure_future(self._drain(run_id))
                self._tasks.add(task)
                task.add_done_callback(self._tasks.discard)
        return await asyncio.shield(slot)

    async def _drain(self, run_id: int) -> None:
        """Read for the requests queued on ``run_id`` until none are left; a request that
        comes in during a read waits for the next one."""
        try:
            while (slot := self._queued.pop(run_id, None)) is not None:
                try:
                    value = await anyio.to_thread.run_sync(
                        self._read, run_id, limiter=self._limiter
                    )
                except BaseException as error:
                    slot.set_exception(error)
                    if not isinstance(error, Exception):
                        raise
                else:
                    slot.set_result(value)
        finally:
            self._running.discard(run_id)
            left = self._queued.pop(run_id, None)
            if left is not None:  # cancelled (the server stopping): nobody reads for them
                left.set_exception(SQLAlchemyError("the server is stopping"))


class FinishedRunCache:
    """ASGI middleware: see the module docstring. ``version`` reads a run's version (run
    in a worker thread); at most ``max_bytes`` of bodies are kept, least recently used
    dropped first. ``token``/``auth_reads`` are the app's (``api.auth``): when reads need
    the token, only a request carrying it is answered from here."""

    def __init__(
        self,
        app: ASGIApp,
        *,
        version: Callable[[int], Version | None],
        max_bytes: int = 64 * 2**20,
        token: Callable[[], str | None] = lambda: None,
        auth_reads: Callable[[], bool] = lambda: False,
    ) -> None:
        self.app = app
        self._version = version
        self.max_bytes = max_bytes
        self._token = token
        self._auth_reads = auth_reads
        self._entries: OrderedDict[tuple[str, bytes], _Entry] = OrderedDict()
        self._size = 0
        self._live: dict[int, float] = {}
        self._lock = threading.Lock()
        self._boot = hashlib.sha256(str(time.time_ns()).encode()).hexdigest()[:8]
        self._checks = _Checks(version)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] != "GET":
            await self.app(scope, receive, send)
            return
        match = CACHED_PATH.match(scope["path"])
        if match is None or int(match[1]) > MAX_ID or not self._may_read(scope):
            await self.app(scope, receive, send)
            return
        run_id = int(match[1])
        key = (scope["path"], scope.get("query_string", b""))
        now = time.monotonic()
        entry = self._entries.get(key)
        if entry is None and self._live.get(run_id, 0.0) > now:
            await self.app(scope, receive, send)
            return
        try:
            version = await self._checks.version(run_id)
        except SQLAlchemyError:  # the database down or locked: the routes answer it (503) as ever
            await self.app(scope, receive, send)
            return
        if not final(version):
            self._forget(run_id)
            if version is not None:
                self._live[run_id] = now + LIVE_RECHECK_SECONDS
                if len(self._live) > 10_000:
                    self._live = {k: v for k, v in self._live.items() if v > now}
            await self.app(scope, receive, send)
            return
        self._live.pop(run_id, None)
        if entry is not None and entry.version == version:
            with self._lock:
                if key in self._entries:
                    self._entries.move_to_end(key)
            await self._answer(entry, scope, send)
            return
        assert version is not None
        await self._pass_and_keep(key, version, scope, receive, send)

    def _may_read(self, scope: Scope) -> bool:
        token = self._token()
        if token is None or not self._auth_reads():
            return True
        given = b""
        for name, value in scope["headers"]:
            if name.lower() == b"authorization":
                given = value
        scheme, _, rest = given.partition(b" ")
        return scheme.lower() == b"bearer" and hmac.compare_digest(
            rest.strip(), token.encode("utf-8")
        )

    async def _answer(self, entry: _Entry, scope: Scope, send: Send) -> None:
        for name, value in scope["headers"]:
            if name.lower() == b"if-none-match" and _matches(value, entry.etag):
                headers = [(b"etag", entry.etag), (b"cache-control", b"no-cache")]
                await send({"type": "http.response.start", "status": 304, "headers": headers})
                await send({"type": "http.response.body", "body": b""})
                return
        await send({"type": "http.response.start", "status": 200, "headers": entry.headers})
        await send({"type": "http.response.body", "body": entry.body})

    async def _pass_and_keep(
        self, key: tuple[str, bytes], version: Version, scope: Scope, receive: Receive, send: Send
    ) -> None:
        """The route's answer, sent on as it comes and kept when it is a whole 200."""
        etag = f'W/"{self._boot}-{_stamp(version)}"'.encode("ascii")
        started: Message | None = None
        chunks: list[bytes] = []
        size = 0

        async def keep(message: Message) -> None:
            nonlocal started, size
            if message["type"] == "http.response.start":
                started = message
                if message["status"] == 200:
                    message = {
                        **message,
                        "headers": [
                            *message.get("headers", []),
                            (b"etag", etag),
                            (b"cache-control", b"no-cache"),
                        ],
                    }
                    started = message
            elif message["type"] == "http.response.body" and started is not None:
                chunk = message.get("body", b"")
                size += len(chunk)
                chunks.append(chunk)
                if not message.get("more_body", False) and started["status"] == 200:
                    self._store(
                        key, _Entry(version, etag, list(started["headers"]), b"".join(chunks))
                    )
            await send(message)

        await self.app(scope, receive, keep)

    def _store(self, key: tuple[str, bytes], entry: _Entry) -> None:
        if len(entry.body) > self.max_bytes // 16:
            return
        with self._lock:
            old = self._entries.pop(key, None)
            if old is not None:
                self._size -= len(old.body)
            self._entries[key] = entry
            self._size += len(entry.body)
            while self._size > self.max_bytes and self._entries:
                _, dropped = self._entries.popitem(last=False)
                self._size -= len(dropped.body)

    def _forget(self, run_id: int) -> None:
        """Drop every answer about ``run_id`` (deleted, resumed, or changed)."""
        prefix = f"/runs/{run_id}"
        with self._lock:
            for key in [
                k for k in self._entries if k[0] == prefix or k[0].startswith(prefix + "/")
            ]:
                self._size -= len(self._entries.pop(key).body)


def _stamp(version: Version) -> str:
    moment = version[1]
    return "0" if moment is None else str(int(moment.timestamp() * 1_000_000))


def _matches(header: bytes, etag: bytes) -> bool:
    wanted = [part.strip() for part in header.split(b",")]
    return b"*" in wanted or etag in wanted or etag.removeprefix(b"W/") in wanted
