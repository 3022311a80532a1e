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

Identical reads that come in together share one answer: a read of a live run, the lists
of runs and studies, a study and its curves are computed once for all the identical
requests (same path, query and token) that arrived before that computation started, so
20 dashboards polling one live run cost one query round, not 20, and no answer is older
than its request.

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
from collections.abc import Awaitable, Callable, Hashable, MutableMapping
from dataclasses import dataclass
from datetime import datetime
from typing import Any, Generic, TypeVar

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

SHARED_PATH = re.compile(r"^/(?:runs|studies(?:/[0-9]{1,10}(?:/curves)?)?)$")
"""Other reads whose identical concurrent requests share one answer: the lists of runs and
studies, a study and its curves."""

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


K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class _SingleFlight(Generic[K, V]):
    """One computation at a time per key, shared by every caller that came in before it
    started: 20 clients asking the same thing cost one computation per round, not 20, and
    no caller gets a result computed before it asked (one arriving during a computation
    waits for the next)."""

    def __init__(self) -> None:
        self._queued: dict[K, tuple[asyncio.Future[V], Callable[[], Awaitable[V]]]] = {}
        self._running: set[K] = set()
        self._tasks: set[asyncio.Future[None]] = set()

    async def get(self, key: K, compute: Callable[[], Awaitable[V]]) -> V:
        queued = self._queued.get(key)
        if queued is None:
            queued = (asyncio.get_running_loop().create_future(), compute)
            self._queued[key] = queued
            if key not in self._running:
                self._running.add(key)
                task = asyncio.ensure_future(self._drain(key))
                self._tasks.add(task)
                task.add_done_callback(self._tasks.discard)
        return await asyncio.shield(queued[0])

    async def _drain(self, key: K) -> None:
        try:
            while (queued := self._queued.pop(key, None)) is not None:
                slot, compute = queued
                try:
                    value = await compute()
                except BaseException as error:
                    slot.set_exception(error)
                    slot.exception()  # retrieved: a caller that left must not log it
                    if not isinstance(error, Exception):
                        raise
                else:
                    slot.set_result(value)
        finally:
            self._running.discard(key)
            left = self._queued.pop(key, None)
            if left is not None:  # cancelled (the server stopping): nobody computes for them
                left[0].cancel()


@dataclass(frozen=True, slots=True)
class _Answer:
    status: int
    headers: list[tuple[bytes, bytes]]
    body: bytes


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
        self._limiter = anyio.CapacityLimiter(4)
        self._checks: _SingleFlight[int, Version | None] = _SingleFlight()
        self._reads: _SingleFlight[tuple[str, bytes, bytes], _Answer] = _SingleFlight()

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] != "GET":
            await self.app(scope, receive, send)
            return
        path = scope["path"]
        match = CACHED_PATH.match(path)
        if match is None or int(match[1]) > MAX_ID:
            if SHARED_PATH.match(path):
                await self._send(await self._read(scope), send)
            else:
                await self.app(scope, receive, send)
            return
        if not self._may_read(scope):  # the routes answer the 401
            await self.app(scope, receive, send)
            return
        run_id = int(match[1])
        key = (path, scope.get("query_string", b""))
        now = time.monotonic()
        entry = self._entries.get(key)
        if entry is None and self._live.get(run_id, 0.0) > now:
            await self._send(await self._read(scope), send)
            return
        try:
            version = await self._checks.get(run_id, lambda: self._check(run_id))
        except SQLAlchemyError:  # the database down or locked: the routes answer it (503) as ever
            await self.app(scope, receive, send)
            return
        if not final(version):
            self._forget(run_id)
            if version is not None:
                self._live[run_id] = now + LIVE_RECHECK_SECONDS
                if len(self._live) > 10_000:
                    self._live = {k: v for k, v in self._live.items() if v > now}
            await self._send(await self._read(scope), send)
            return
        self._live.pop(run_id, None)
        if entry is None or entry.version != version:
            assert version is not None
            answer = await self._read(scope)
            if answer.status != 200:
                await self._send(answer, send)
                return
            etag = f'W/"{self._boot}-{_stamp(version)}"'.encode("ascii")
            headers = [*answer.headers, (b"etag", etag), (b"cache-control", b"no-cache")]
            entry = _Entry(version, etag, headers, answer.body)
            self._store(key, entry)
        else:
            with self._lock:
                if key in self._entries:
                    self._entries.move_to_end(key)
        for name, value in scope["headers"]:
            if name.lower() == b"if-none-match" and _matches(value, entry.etag):
                headers = [(b"etag", entry.etag), (b"cache-control", b"no-cache")]
                await self._send(_Answer(304, headers, b""), send)
                return
        await self._send(_Answer(200, entry.headers, entry.body), send)

    async def _check(self, run_id: int) -> Version | None:
        return await anyio.to_thread.run_sync(self._version, run_id, limiter=self._limiter)

    async def _read(self, scope: Scope) -> _Answer:
        """The routes' answer to this request, computed once for all the identical
        requests that came in before the computation started (``_SingleFlight``)."""
        auth = b""
        for name, value in scope["headers"]:
            if name.lower() == b"authorization":
                auth = value
        key = (scope["path"], scope.get("query_string", b""), auth)
        return await self._reads.get(key, lambda: self._render(dict(scope)))

    async def _render(self, scope: Scope) -> _Answer:
        """Run the routes on ``scope`` (a GET: no body), keeping what they send."""
        done = asyncio.Event()
        asked = False
        status = 500
        headers: list[tuple[bytes, bytes]] = []
        chunks: list[bytes] = []

        async def receive() -> Message:
            nonlocal asked
            if not asked:
                asked = True
                return {"type": "http.request", "body": b"", "more_body": False}
            await done.wait()
            return {"type": "http.disconnect"}

        async def send(message: Message) -> None:
            nonlocal status, headers
            if message["type"] == "http.response.start":
                status = int(message["status"])
                headers = list(message.get("headers", []))
            elif message["type"] == "http.response.body":
                chunks.append(bytes(message.get("body", b"")))

        try:
            await self.app(scope, receive, send)
        finally:
            done.set()
        return _Answer(status, headers, b"".join(chunks))

    @staticmethod
    async def _send(answer: _Answer, send: Send) -> None:
        await send(
            {"type": "http.response.start", "status": answer.status, "headers": answer.headers}
        )
        await send({"type": "http.response.body", "body": answer.body})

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
