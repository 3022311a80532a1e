"""``robofarm node``: start a machine's part of a farm, the same way everywhere.

The docker-compose file, the cluster guide and the topology test all start nodes with these
commands, so a cluster started by hand behaves like a composed one: Ray's own ``ray start``
underneath, always with token authentication and robofarm's network settings
(``coordinator.rayenv``), and on the head, optionally, ``robofarm serve`` (the API and a
coordinator) once Ray is up.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import FrameType

from robofarm.coordinator.physics import node_resources
from robofarm.coordinator.rayenv import apply_cluster_env
from robofarm.worker.stack import current

TOKEN_ENV = "RAY_AUTH_TOKEN"
TOKEN_PATH_ENV = "RAY_AUTH_TOKEN_PATH"
READY_LINE = "Ray runtime started"
NOT_JOINED = 3
"""The exit code of a worker that did not join because its physics is not the work's."""


class NodeError(ValueError):
    """A node cannot start as asked (no token, no ray); one line, exit code 2."""


def new_token() -> str:
    """A token in Ray's own format (``ray get-auth-token --generate``: 32 random bytes, hex)."""
    return secrets.token_hex(32)


def write_token(path: Path) -> None:
    """Write a new token readable by its owner only; never overwrite one (nodes share it)."""
    if path.exists():
        raise NodeError(f"--out: {path} exists; every node of a cluster must share one token")
    path.parent.mkdir(parents=True, exist_ok=True)
    _create_token_file(path)


def _create_token_file(path: Path) -> None:
    """A new token at ``path``, readable by its owner only; FileExistsError if one is there."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w", encoding="ascii") as handle:
        handle.write(new_token() + "\n")


def default_token_path() -> Path:
    """Where Ray looks for a token when neither variable names one (``~/.ray/auth_token``)."""
    return Path.home() / ".ray" / "auth_token"


def ensure_local_token(environ: Mapping[str, str]) -> None:
    """Give a machine's embedded Ray the token Ray would make for it, without Ray's log line.

    Ray writes ``~/.ray/auth_token`` itself when a process starts a cluster with no token,
    but says so on standard error in its C++ log format, the first time only: a user's first
    ``robofarm run`` printed a line no later run prints, amid robofarm's own. This writes the
    same file, in Ray's format, where neither variable names a token and the file is missing.
    """
    if environ.get(TOKEN_ENV, "").strip() or environ.get(TOKEN_PATH_ENV, "").strip():
        return
    path = default_token_path()
    if path.exists():
        return
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    try:
        _create_token_file(path)
    except FileExistsError:  # another process made it meanwhile: that one is Ray's token
        return


def check_token(environ: dict[str, str]) -> None:
    """Refuse, with a NodeError saying how to give one, a node without the cluster's token.

    Ray falls back to ``~/.ray/auth_token`` too, but a farm's nodes must agree on one
    token, so robofarm asks for it explicitly rather than let each machine use its own.
    """
    if environ.get(TOKEN_ENV, "").strip():
        return
    path = environ.get(TOKEN_PATH_ENV, "").strip()
    if not path:
        raise NodeError(
            f"no Ray token: set {TOKEN_PATH_ENV} to the cluster's token file (create one "
            f"with `robofarm node token --out FILE`) on every node and client"
        )
    try:
        text = Path(path).read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError) as error:
        raise NodeError(f"{TOKEN_PATH_ENV}={path}: cannot read the token ({error})") from None
    if not text:
        raise NodeError(f"{TOKEN_PATH_ENV}={path}: the token file is empty")


def node_environment() -> dict[str, str]:
    env = dict(os.environ)
    apply_cluster_env(env)
    check_token(env)
    return env


RAY_WORKER_PORTS = (10002, 19999)
"""Ray's default ``--min-worker-port`` and ``--max-worker-port``: a GCS port among them
collides with the workers' own and ``ray start`` fails with a long traceback."""


def check_port_free(port: int) -> None:
    """Ray's GCS listens on every interface; a port taken on any of them (here: Redis on
    127.0.0.1:6379) makes `ray start` fail after a long wait with a traceback."""
    if not 0 < port < 65536:
        raise NodeError(f"--port {port}: must be a port number 1-65535")
    low, high = RAY_WORKER_PORTS
    if low <= port <= high:
        raise NodeError(
            f"--port {port}: inside Ray's worker ports {low}-{high}, which its workers "
            "take for themselves; give the head a port outside them (default 6379)"
        )
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as servers bind
        try:
            probe.bind(("0.0.0.0", port))
        except OSError as error:
            raise NodeError(
                f"--port {port}: already in use on this machine ({error.strerror}); another "
                "Ray head or a Redis server? Give the head another --port"
            ) from None


UNIX_SOCKET_PATH = 107
"""Linux's limit on an AF_UNIX socket's path (``sun_path`` less its terminating NUL)."""
RAY_SOCKET_SUFFIX = len("/session_2026-12-24_09-03-46_129292_4194304/sockets/plasma_store")
"""The longest path Ray puts a socket at under its temp dir (a session's, with a 7-digit
process id: ``plasma_store`` is the longest of its socket names)."""


def check_temp_dir(temp_dir: str) -> None:
    """Ray puts its sockets under ``--temp-dir`` and fails after starting, with a traceback,
    when their paths pass Linux's limit: say so before starting it."""
    longest = len(os.fsencode(temp_dir.rstrip("/"))) + RAY_SOCKET_SUFFIX
    if longest > UNIX_SOCKET_PATH:
        room = UNIX_SOCKET_PATH - RAY_SOCKET_SUFFIX
        raise NodeError(
            f"--temp-dir {temp_dir}: too long for Ray's sockets under it (paths of up to "
            f"{longest} bytes, Linux allows {UNIX_SOCKET_PATH}); give one of at most {room} "
            f"bytes, e.g. /tmp/robofarm-ray"
        )


def ray_executable() -> str:
    beside = Path(sys.executable).with_name("ray")
    if beside.exists():
        return str(beside)
    found = shutil.which("ray")
    if found is None:
        raise NodeError("ray: the `ray` command is not installed beside robofarm")
    return found


def ray_start_argv(
    *,
    head: bool,
    address: str | None,
    port: int,
    num_cpus: int | None,
    node_ip_address: str | None,
    temp_dir: str | None,
    object_store_memory: int | None = None,
) -> list[str]:
    argv = [ray_executable(), "start", "--block", "--disable-usage-stats"]
    # This machine's physics, as a custom resource (a run's tasks ask for it, so Ray places
    # them only here if it is theirs) and as labels (what a coordinator names when no node
    # has a run's physics): coordinator.physics.
    here = current(native_filter=False)
    argv.append(f"--resources={json.dumps(node_resources(here.fingerprint))}")
    argv.append("--labels=" + ",".join(f"{k}={v}" for k, v in here.labels().items()))
    if head:
        argv += ["--head", f"--port={port}", "--include-dashboard=false"]
    else:
        if not address:
            raise NodeError("--address: a worker node needs the head's HOST:PORT")
        argv.append(f"--address={address}")
    if num_cpus is not None:
        argv.append(f"--num-cpus={num_cpus}")
    if node_ip_address:
        argv.append(f"--node-ip-address={node_ip_address}")
    if temp_dir:
        argv.append(f"--temp-dir={temp_dir}")
    if object_store_memory is not None:
        argv.append(f"--object-store-memory={object_store_memory}")
    return argv


def physics_refusal(wanted: Sequence[str]) -> str | None:
    """None if this machine simulates one of the ``wanted`` physics fingerprints (or none is
    asked for); else the line that names this node and its stack.

    A batch job's nodes are checked as they start (``robofarm slurm``): a node installed
    from another lock would evaluate nothing of the job's work, since its tasks ask for
    their physics, yet it would count in the farm's CPUs and hide why the job runs slow.
    """
    if not wanted:
        return None
    here = current(native_filter=False)
    if here.fingerprint in wanted:
        return None
    parts = ", ".join(f"{name} {value}" for name, value in here.physics_parts().items())
    return (
        f"{socket.gethostname()} simulates physics {here.fingerprint} ({parts}), not this "
        f"job's {' or '.join(wanted)}; install robofarm on it from requirements.lock"
    )


def wait_for_port(address: str, timeout: float) -> bool:
    """Whether ``HOST:PORT`` accepts a connection within ``timeout`` seconds: a worker
    started beside its head (as a batch job's steps are) waits for the head's GCS
    rather than let ``ray start`` give up on it."""
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        raise NodeError(f"--address {address}: must be HOST:PORT")
    deadline = time.monotonic() + timeout
    while True:
        try:
            with socket.create_connection((host, int(port)), timeout=2.0):
                return True
        except OSError:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.5)


class _Supervisor:
    """Children that live and die together: when one ends, or a signal comes, all stop."""

    def __init__(self) -> None:
        self.children: list[subprocess.Popen[str]] = []
        self.signalled = threading.Event()

    def start(
        self, argv: Sequence[str], env: dict[str, str], ready: threading.Event | None = None
    ) -> subprocess.Popen[str]:
        """Start a child whose output is echoed here; ``ready`` is set once it prints
        Ray's ready line."""
        # Own process group: a signal to the group of `ray start` reaches its raylet and GCS.
        child = subprocess.Popen(
            list(argv),
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        self.children.append(child)
        threading.Thread(target=_echo, args=(child, ready), daemon=True).start()
        return child

    def on_signal(self, signum: int, frame: FrameType | None) -> None:
        self.signalled.set()

    def wait(self, timeout: float = 30.0) -> int:
        """Until a child ends or a signal comes; then stop every child, SIGKILL after
        ``timeout``. 0 after a signal, else the exit code of the child that ended first."""
        first: int | None = None
        while first is None and not self.signalled.is_set():
            first = next((c.poll() for c in self.children if c.poll() is not None), None)
            if first is None:
                self.signalled.wait(0.2)
        for child in self.children:
            if child.poll() is None:
                _signal_group(child, signal.SIGTERM)
        deadline = time.monotonic() + timeout
        for child in self.children:
            try:
                child.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _signal_group(child, signal.SIGKILL)
                child.wait()
        if self.signalled.is_set():
            return 0
        return first if first else 1  # a node that ends on its own has failed


def _signal_group(child: subprocess.Popen[str], signum: int) -> None:
    try:
        os.killpg(child.pid, signum)
    except ProcessLookupError:
        return


def _echo(child: subprocess.Popen[str], ready: threading.Event | None) -> None:
    stream = child.stdout
    if stream is None:
        return
    for line in stream:
        sys.stdout.write(line)
        sys.stdout.flush()
        if ready is not None and READY_LINE in line:
            ready.set()


def run_node(
    *,
    head: bool,
    address: str | None,
    port: int,
    num_cpus: int | None,
    node_ip_address: str | None,
    temp_dir: str | None,
    serve_argv: Sequence[str] | None,
    object_store_memory: int | None = None,
    physics: Sequence[str] = (),
    start_timeout: float = 120.0,
) -> int:
    """Run ``ray start --block`` (and on a head, ``robofarm serve`` once Ray is up) until
    SIGTERM/SIGINT or until either ends; returns the exit code to leave with.

    ``physics``, where given, are the fingerprints this node's work needs: a worker of
    other physics does not join (``NOT_JOINED``), a head of other physics starts without
    CPUs (the farm still needs its head), each saying why in one line."""
    env = node_environment()
    if temp_dir:
        check_temp_dir(temp_dir)
    refusal = physics_refusal(physics)
    if refusal is not None:
        if not head:
            sys.stderr.write(f"robofarm node: not joining: {refusal}\n")
            return NOT_JOINED
        sys.stderr.write(f"robofarm node: head without CPUs: {refusal}\n")
        num_cpus = 0
    if head:
        check_port_free(port)
    elif address and not wait_for_port(address, start_timeout):
        sys.stderr.write(f"robofarm node: no head answers at {address} after {start_timeout:g} s\n")
        return 1
    # The address Ray would pick, made explicit: the head's own driver (`robofarm serve`)
    # must connect under the IP its raylet registered with.
    node_ip = node_ip_address or this_node_ip()
    argv = ray_start_argv(
        head=head,
        address=address,
        port=port,
        num_cpus=num_cpus,
        node_ip_address=node_ip,
        temp_dir=temp_dir,
        object_store_memory=object_store_memory,
    )
    supervisor = _Supervisor()
    previous = {
        signum: signal.signal(signum, supervisor.on_signal)
        for signum in (signal.SIGTERM, signal.SIGINT)
    }
    try:
        ready = threading.Event()
        ray_child = supervisor.start(argv, env, ready)
        deadline = time.monotonic() + start_timeout
        while not ready.wait(0.2):
            if ray_child.poll() is not None or supervisor.signalled.is_set():
                return supervisor.wait()
            if time.monotonic() > deadline:
                sys.stderr.write(f"robofarm node: ray start not ready after {start_timeout} s\n")
                supervisor.signalled.set()
                supervisor.wait()
                return 1
        if serve_argv is not None:
            serve_env = dict(env)
            serve_env["RAY_ADDRESS"] = f"{node_ip}:{port}"
            supervisor.start(serve_argv, serve_env)
        return supervisor.wait()
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def this_node_ip() -> str:
    """The address other nodes reach this machine at, as Ray itself picks it."""
    from ray.util import get_node_ip_address

    return str(get_node_ip_address())  # type: ignore[no-untyped-call]
