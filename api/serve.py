"""``robofarm serve``: the REST API under uvicorn, with a coordinator beside it.

One process is the whole embedded deployment: the API writes the runs a client launches,
and a coordinator in a background thread (``serve_runs``, as ``robofarm coordinator``
runs it) claims and drives them. On SIGINT or SIGTERM uvicorn finishes the requests in
flight, then the coordinator is stopped: the run it drives keeps every result back so far
and its lease is released, so the next ``serve``, ``coordinator`` or ``resume`` carries it
on at once. With ``--no-coordinator`` the API only queues runs for coordinators elsewhere.
"""

from __future__ import annotations

import gc
import ipaddress
import os
import signal
import socket
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import Any

from fastapi import FastAPI
from sqlalchemy import Engine
from sqlalchemy.exc import OperationalError

from robofarm import db
from robofarm.coordinator.child import ChildProcessDispatcher
from robofarm.coordinator.dispatch import Dispatcher
from robofarm.coordinator.errors import FarmError

STOP_GRACE_SECONDS = 30.0
"""How long shutting down waits for the coordinator: it stops within a second (with
``--local`` it kills the child process evaluating a robot, which stays pending). A second
signal stops waiting (exit 130); the run is then resumed once its lease expires."""


class ServeError(ValueError):
    """Bad input to ``robofarm serve`` (an address that cannot be listened on): exit 2."""


ENV_TOKEN = "ROBOFARM_API_TOKEN"
ENV_TOKEN_FILE = "ROBOFARM_API_TOKEN_FILE"
"""A file holding the API token (a Docker secret), as ``--token-file`` names one."""
ENV_AUTH_READS = "ROBOFARM_API_AUTH_READS"


def is_loopback(host: str) -> bool:
    """``localhost``, 127.0.0.0/8 or ::1: only this machine can reach the server."""
    name = host.strip().strip("[]").lower()
    if name == "localhost":
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def read_token_file(path: Path) -> str:
    """The token in ``path``, stripped; an unreadable or empty file is a ``ServeError``
    naming it. (A world-readable file is accepted: Compose mounts its secrets with the
    host file's mode.)"""
    try:
        token = path.read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError) as error:
        reason = error.strerror if isinstance(error, OSError) else "not UTF-8 text"
        raise ServeError(f"--token-file {path}: cannot read it ({reason or error})") from None
    if not token:
        raise ServeError(f"--token-file {path}: empty")
    return token


def api_token(token_file: Path | None) -> str | None:
    """The API token: ``--token-file``, else ``$ROBOFARM_API_TOKEN``, else the file in
    ``$ROBOFARM_API_TOKEN_FILE``; None when there is none."""
    if token_file is not None:
        return read_token_file(token_file)
    from_env = os.environ.get(ENV_TOKEN)
    if from_env is not None:
        if not from_env.strip():
            raise ServeError(f"${ENV_TOKEN}: empty")
        return from_env.strip()
    path = os.environ.get(ENV_TOKEN_FILE, "").strip()
    return read_token_file(Path(path)) if path else None


def auth_reads_from_env() -> bool:
    value = os.environ.get(ENV_AUTH_READS, "").strip().lower()
    if value in ("", "0", "false", "no"):
        return False
    if value in ("1", "true", "yes"):
        return True
    raise ServeError(f"${ENV_AUTH_READS}: {value!r} is not 1 or 0")


def _log(message: str) -> None:
    sys.stderr.write(f"robofarm serve: {message}\n")
    sys.stderr.flush()


AddrInfo = tuple[socket.AddressFamily, socket.SocketKind, int, str, tuple[Any, ...]]


def resolve(host: str, port: int) -> AddrInfo:
    """Where ``host:port`` would listen; a bad port or host is one line naming the flag."""
    if not 0 < port < 65536:
        raise ServeError(f"--port {port}: must be a port number 1-65535")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as error:
        raise ServeError(f"--host {host!r}: cannot resolve it ({error.strerror})") from None
    return infos[0]


def listen(host: str, port: int, info: AddrInfo | None = None) -> socket.socket:
    """A socket bound to ``host:port``, made here so that a bad host or a taken port is one
    line naming the flag, before anything else (Ray, the coordinator) is started."""
    family, kind, proto, _, address = info or resolve(host, port)
    sock = socket.socket(family, kind, proto)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(address)
    except OSError as error:
        sock.close()
        raise ServeError(
            f"--port {port}: cannot listen on {host} ({error.strerror or error})"
        ) from None
    sock.set_inheritable(True)
    return sock


class _CoordinatorThread:
    """``serve_runs`` in a daemon thread, stopped through its ``stop`` event.

    The known ways for it to end early (the database gone for longer than the retries, the
    farm lost) are kept in ``failure`` for the main thread to report as one line; anything
    else is a bug and keeps its traceback. Either way ``shutdown`` is set so the server
    exits too: an API whose runs are never driven must not look healthy.
    """

    def __init__(
        self,
        *,
        sessions: db.SessionFactory,
        dispatcher: Dispatcher,
        poll_seconds: float,
        lease_ttl: float,
        shutdown: threading.Event,
        concurrent_runs: int | None = None,
    ) -> None:
        self.stop = threading.Event()
        self.failure: BaseException | None = None
        self.ended_by_itself = False
        self._sessions = sessions
        self._dispatcher = dispatcher
        self._poll = poll_seconds
        self._lease_ttl = lease_ttl
        self._concurrent_runs = concurrent_runs
        self._shutdown = shutdown
        self._thread = threading.Thread(target=self._run, name="coordinator", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def join(self, timeout: float) -> bool:
        """Wait for the thread; True if it ended."""
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def _run(self) -> None:
        from robofarm.coordinator.driving import serve_runs

        try:
            serve_runs(
                self._sessions,
                local=False,
                ray_address=None,
                poll_seconds=self._poll,
                once=False,
                lease_ttl=self._lease_ttl,
                log=_log,
                stop=self.stop,
                dispatcher=self._dispatcher,
                concurrent_runs=self._concurrent_runs,
            )
        except (OperationalError, db.TransientError, FarmError) as error:
            self.failure = error
        finally:
            self.ended_by_itself = not self.stop.is_set()
            self._shutdown.set()


def _run_server(app: FastAPI, sock: socket.socket, shutdown: threading.Event) -> None:
    """uvicorn on ``sock`` until a signal, or until ``shutdown`` is set (the coordinator
    died, or a signal came before uvicorn took the signals over)."""
    import uvicorn

    config = uvicorn.Config(app, log_level="info", lifespan="on", timeout_graceful_shutdown=10)
    server = uvicorn.Server(config)

    def watch() -> None:
        shutdown.wait()
        server.should_exit = True

    threading.Thread(target=watch, name="serve-shutdown", daemon=True).start()
    # What start-up made (FastAPI, SQLAlchemy, pydantic, MuJoCo, the learner: a quarter of a
    # million objects) lives as long as the server. Frozen, the collector's full passes no
    # longer walk it: under bench api's load each had stalled every request for 0.3-0.4 s.
    gc.collect()
    gc.freeze()
    server.run(sockets=[sock])


@contextmanager
def _signals(shutdown: threading.Event) -> Iterator[None]:
    """SIGINT and SIGTERM while serving. uvicorn takes over both while it runs (a graceful
    stop) and afterwards re-raises the signal to the handler it found, this one, which only
    marks the shutdown, so the coordinator is stopped and the exit code is 0. A signal
    before uvicorn runs does the same; one more while the coordinator is being stopped
    gives up waiting (KeyboardInterrupt: exit 130)."""
    if threading.current_thread() is not threading.main_thread():  # no signals to handle
        yield
        return

    def handler(_signum: int, _frame: FrameType | None) -> None:
        if shutdown.is_set():
            raise KeyboardInterrupt
        shutdown.set()

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def serve(
    *,
    host: str,
    port: int,
    database_url: str | None,
    local: bool,
    ray_address: str | None,
    coordinator: bool,
    poll_seconds: float,
    lease_ttl: float,
    concurrent_runs: int | None = None,
    token: str | None = None,
    auth_reads: bool = False,
) -> int:
    """Serve the API until SIGINT/SIGTERM; returns the exit code (0 after a clean stop).

    On any address but loopback a ``token`` is required (``ServeError`` before binding);
    with one, mutating requests (and reads, with ``auth_reads``) need it as a bearer token.
    """
    from robofarm.api import create_app
    from robofarm.coordinator.driving import make_dispatcher
    from robofarm.db.naming import db_option

    if not coordinator and (local or ray_address):
        flag = "--local" if local else "--ray-address"
        raise ServeError(f"{flag}: only with a coordinator (drop --no-coordinator)")
    info = resolve(host, port)
    if token is None and not (is_loopback(host) or is_loopback(str(info[4][0]))):
        raise ServeError(
            f"--host {host}: not loopback, so the API needs a token: set {ENV_TOKEN} "
            "or --token-file PATH"
        )
    if auth_reads and token is None:
        raise ServeError("--auth-reads: needs a token (ROBOFARM_API_TOKEN or --token-file PATH)")
    sock = listen(host, port, info)
    shutdown = threading.Event()
    worker: _CoordinatorThread | None = None
    dispatcher: Dispatcher | None = None
    engine: Engine | None = None
    try:
        # a bad URL: ValueError; the database down: OperationalError
        app = create_app(
            database_url=database_url, api_token=token, auth_reads=auth_reads, cache_finished=True
        )
        if coordinator:
            # In the main thread, where ray.init belongs, before the server starts (so a farm
            # that refuses us is one line) and before the signals are taken over: ray.init
            # sets a SIGTERM handler of its own (sys.exit), which must not be the one left.
            # With --local the robots are evaluated in a child process, not beside the
            # routes: in this one they would hold the GIL the requests need.
            dispatcher = (
                ChildProcessDispatcher()
                if local
                else make_dispatcher(local=False, ray_address=ray_address)
            )
        with _signals(shutdown):
            if dispatcher is not None:
                engine = db.make_engine(database_url)
                worker = _CoordinatorThread(
                    sessions=db.session_factory(engine),
                    dispatcher=dispatcher,
                    poll_seconds=poll_seconds,
                    lease_ttl=lease_ttl,
                    shutdown=shutdown,
                    concurrent_runs=concurrent_runs,
                )
                worker.start()
                _log(f"coordinator started ({'in this process' if local else 'on Ray'})")
            else:
                _log(
                    "no coordinator here: runs stay queued for a "
                    f"`robofarm coordinator{db_option(database_url)}`"
                )
            shown = f"[{host}]" if ":" in host else host
            _log(f"API on http://{shown}:{port} (its docs at /docs and /redoc)")
            if token is not None:
                _log("bearer token required for " + ("every request" if auth_reads else "changes"))
            try:
                _run_server(app, sock, shutdown)
            finally:
                shutdown.set()
                if worker is not None:
                    worker.stop.set()
                    if not worker.join(STOP_GRACE_SECONDS):
                        _log(
                            "the coordinator is still busy; its run resumes once its lease "
                            f"expires ({lease_ttl:g} s)"
                        )
    finally:
        sock.close()
        if dispatcher is not None:
            dispatcher.close()
        if engine is not None:
            engine.dispose()
    if worker is not None and worker.failure is not None:
        _log(f"error: the coordinator stopped: {_one_line(worker.failure)}")
        return 1
    if worker is not None and worker.ended_by_itself:
        _log("error: the coordinator stopped unexpectedly (see the traceback above)")
        return 1
    _log("stopped")
    return 0


def _one_line(error: BaseException) -> str:
    cause = getattr(error, "orig", None) or error
    return (str(cause).strip().splitlines() or [type(cause).__name__])[0]
