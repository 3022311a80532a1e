"""Test hosts in network namespaces, and a real Ray cluster across them.

``TestNetwork`` makes a private LAN on this machine: a bridge in a namespace of its own
and one namespace per test host, each with a veth pair into the bridge (``eth0`` inside
the host, ``v-<role>`` at the bridge). Each host has only ``lo`` and ``eth0``, addresses
from ``SUBNET`` and no default route, so a packet between two hosts crosses a real
interface, and nothing a host sends can leave the test network. Every host command runs
through ``ip netns exec`` in a UTS namespace of its own whose hostname is the namespace's
name, so ``socket.gethostname()`` tells the hosts apart.

``RayCluster`` starts ``ray start --block`` on these hosts with token authentication
(one token, in a file that ``RAY_AUTH_TOKEN_PATH`` names; ``HOME`` is an empty directory,
so the machine's own ``~/.ray/auth_token`` is never read), a ``--temp-dir`` per node and
a Ray driver that runs on the head host too.

Teardown kills by namespace (``ip netns pids``), which catches every process a host has
started, whatever its process group, and nothing else; never ``ray stop``, which would
kill every Ray on the machine. Everything is undone by ``close``, also after a failure.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

# Only ever assigned to interfaces this module creates, inside its own namespaces.
SUBNET = "10.213.7"
PREFIX_LEN = 24
BRIDGE = "br0"
HOST_IFACE = "eth0"

VENV_BIN = Path(sys.executable).parent
PYTHON = str(VENV_BIN / "python")
RAY = str(VENV_BIN / "ray")
PROJECT = Path(__file__).resolve().parents[2]

# Run inside a host namespace: one ICMP echo to argv[1]; exit 0 on the reply.
_PING = r"""
import os, socket, struct, sys, time

def checksum(data):
    if len(data) % 2:
        data += b"\0"
    total = sum(struct.unpack(f"!{len(data) // 2}H", data))
    total = (total >> 16) + (total & 0xFFFF)
    total += total >> 16
    return ~total & 0xFFFF

dst, timeout = sys.argv[1], float(sys.argv[2])
ident = os.getpid() & 0xFFFF
payload = b"robofarm-netns-ping"
header = struct.pack("!BBHHH", 8, 0, 0, ident, 1)
packet = struct.pack("!BBHHH", 8, 0, checksum(header + payload), ident, 1) + payload
sock = socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_ICMP)
sock.settimeout(timeout)
deadline = time.monotonic() + timeout
sock.sendto(packet, (dst, 0))
while time.monotonic() < deadline:
    try:
        data, (src, _) = sock.recvfrom(2048)
    except socket.timeout:
        break
    ihl = (data[0] & 0x0F) * 4
    kind, _, _, rid, _ = struct.unpack("!BBHHH", data[ihl : ihl + 8])
    if src == dst and kind == 0 and rid == ident:
        sys.exit(0)
sys.exit(1)
"""


class NetnsError(RuntimeError):
    """A namespace, link or process of the test network did not do what it was told."""


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    out = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)
    if check and out.returncode != 0:
        raise NetnsError(f"ip {' '.join(args)}: {out.stderr.strip()}")
    return out


def netns_pids(netns: str) -> list[int]:
    """Every process in the network namespace ``netns`` (all of them ours: we made it)."""
    out = _ip("netns", "pids", netns, check=False)
    return [int(word) for word in out.stdout.split()] if out.returncode == 0 else []


def kill_netns_processes(netns: str, timeout: float = 15.0) -> None:
    """SIGKILL every process in ``netns`` until none is left."""
    deadline = time.monotonic() + timeout
    while pids := netns_pids(netns):
        for pid in pids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        if time.monotonic() > deadline:
            raise NetnsError(f"{netns}: processes {pids} survive SIGKILL")
        time.sleep(0.05)


@dataclass
class Host:
    """One test host: a network namespace with ``lo`` and ``eth0`` at ``address``."""

    role: str
    netns: str
    address: str
    bridge_port: str
    iface: str = HOST_IFACE

    def command(self, argv: list[str]) -> list[str]:
        """``argv`` run on this host: its network namespace, its own hostname."""
        set_hostname = 'hostname "$0" && exec "$@"'
        return [
            "ip", "netns", "exec", self.netns,
            "unshare", "--uts", "sh", "-c", set_hostname, self.netns, *argv,
        ]  # fmt: skip

    def popen(self, argv: list[str], *, env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
        """Start ``argv`` on this host in a new session (its own process group)."""
        with open(log, "ab") as handle:
            return subprocess.Popen(
                self.command(argv),
                env=env,
                cwd=PROJECT,
                stdin=subprocess.DEVNULL,
                stdout=handle,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )

    def run(
        self, argv: list[str], *, env: dict[str, str], timeout: float = 120
    ) -> subprocess.CompletedProcess[str]:
        """Run ``argv`` on this host to its end; kill it (all of its group) on timeout."""
        proc = subprocess.Popen(
            self.command(argv),
            env=env,
            cwd=PROJECT,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        try:
            stdout, stderr = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            stdout, stderr = proc.communicate()
            raise NetnsError(
                f"{self.role}: {argv[:4]} timed out after {timeout}s\n{stdout}\n{stderr}"
            ) from None
        return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)

    def pids(self) -> list[int]:
        return netns_pids(self.netns)

    def process_titles(self) -> list[str]:
        """The command line (or title: Ray's workers set ``ray::<task>``) of each process."""
        titles = []
        for pid in self.pids():
            with contextlib.suppress(OSError):
                raw = Path(f"/proc/{pid}/cmdline").read_bytes()
                titles.append(raw.replace(b"\0", b" ").decode(errors="replace").strip())
        return titles

    def kill_all(self) -> None:
        """SIGKILL everything running on this host: the host dies, its link stays up."""
        kill_netns_processes(self.netns)

    def link_down(self) -> None:
        """Cut this host's cable: ``eth0`` down, processes left running."""
        _ip("-n", self.netns, "link", "set", self.iface, "down")

    def link_up(self) -> None:
        _ip("-n", self.netns, "link", "set", self.iface, "up")

    def iface_bytes(self) -> tuple[int, int]:
        """(received, sent) bytes of this host's ``eth0``."""
        out = _ip("-n", self.netns, "-j", "-s", "link", "show", self.iface)
        stats = json.loads(out.stdout)[0]["stats64"]
        return int(stats["rx"]["bytes"]), int(stats["tx"]["bytes"])


class TestNetwork:
    """Namespaces ``rf-br-<tag>`` (the bridge) and ``rf-<role>-<tag>`` (the hosts)."""

    __test__ = False  # not a pytest test class

    def __init__(self, tag: str | None = None) -> None:
        self.tag = tag or secrets.token_hex(3)
        self.bridge_netns = f"rf-br-{self.tag}"
        self.hosts: dict[str, Host] = {}
        self._namespaces: list[str] = []  # every namespace made, for teardown
        self._next_address = 1

    def __enter__(self) -> TestNetwork:
        try:
            self._add_netns(self.bridge_netns)
            _ip("-n", self.bridge_netns, "link", "add", BRIDGE, "type", "bridge")
            _ip("-n", self.bridge_netns, "link", "set", BRIDGE, "up")
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _add_netns(self, name: str) -> None:
        _ip("netns", "add", name)
        self._namespaces.append(name)
        _ip("-n", name, "link", "set", "lo", "up")

    def add_host(self, role: str) -> Host:
        """A new host on the bridge, at the next free address of ``SUBNET``."""
        if role in self.hosts:
            raise NetnsError(f"host {role!r} exists")
        if len(f"v-{role}") > 15:
            raise NetnsError(f"role {role!r}: too long for an interface name")
        if self._next_address > 254:
            raise NetnsError("no address left")
        netns = f"rf-{role}-{self.tag}"
        address = f"{SUBNET}.{self._next_address}"
        self._next_address += 1
        port = f"v-{role}"
        self._add_netns(netns)
        # Both ends are born in our namespaces: nothing appears in the machine's own.
        _ip(
            "-n", self.bridge_netns, "link", "add", port,
            "type", "veth", "peer", "name", HOST_IFACE, "netns", netns,
        )  # fmt: skip
        _ip("-n", self.bridge_netns, "link", "set", port, "master", BRIDGE)
        _ip("-n", self.bridge_netns, "link", "set", port, "up")
        _ip("-n", netns, "addr", "add", f"{address}/{PREFIX_LEN}", "dev", HOST_IFACE)
        _ip("-n", netns, "link", "set", HOST_IFACE, "up")
        host = Host(role=role, netns=netns, address=address, bridge_port=port)
        self.hosts[role] = host
        return host

    def ping(self, src: Host, dst: Host, *, attempts: int = 20, timeout: float = 1.0) -> bool:
        """Whether ``src`` gets an ICMP echo reply from ``dst`` (a few tries: links settle)."""
        for _ in range(attempts):
            out = subprocess.run(
                ["ip", "netns", "exec", src.netns, PYTHON, "-c", _PING, dst.address, str(timeout)],
                capture_output=True,
                timeout=timeout + 30,
            )
            if out.returncode == 0:
                return True
            time.sleep(0.1)
        return False

    def close(self) -> None:
        """Kill every process in our namespaces, then delete them (and so their veths)."""
        errors: list[str] = []
        for netns in reversed(self._namespaces):
            try:
                kill_netns_processes(netns)
            except NetnsError as error:
                errors.append(str(error))
            out = _ip("netns", "del", netns, check=False)
            if out.returncode != 0 and netns in list_netns():
                errors.append(f"ip netns del {netns}: {out.stderr.strip()}")
        self._namespaces.clear()
        self.hosts.clear()
        if errors:
            raise NetnsError("; ".join(errors))


def list_netns() -> list[str]:
    out = _ip("netns", "list", check=False)
    return [line.split()[0] for line in out.stdout.splitlines() if line.strip()]


# --- Ray -------------------------------------------------------------------------------

# Ray 2.61's defaults notice a dead node after ~20-65 s (health checks: 5 s initial delay,
# every 3 s, 10 s timeout, 5 misses) and, worse, a link that silently stops carrying
# packets only through gRPC keepalive (client: ping after 300 s, 120 s timeout): until
# then a task's owner waits for the cut-off worker's reply: the run stalls for minutes.
# Every process of a test cluster (nodes and drivers) gets these instead, as in Ray's own
# network-partition test (python/ray/tests/test_network_failure_e2e.py).
# Not tighter: on a busy 2-core machine a starved raylet must not be declared dead.
FAST_FAILURE_DETECTION = {
    "RAY_health_check_initial_delay_ms": "1000",
    "RAY_health_check_period_ms": "1000",
    "RAY_health_check_timeout_ms": "2000",
    "RAY_health_check_failure_threshold": "5",
    "RAY_grpc_keepalive_time_ms": "1000",
    "RAY_grpc_keepalive_timeout_ms": "5000",
    "RAY_grpc_client_keepalive_time_ms": "1000",
    "RAY_grpc_client_keepalive_timeout_ms": "5000",
}

# Set to a directory to keep a copy of each cluster's logs there after teardown.
KEEP_LOGS_ENV = "ROBOFARM_TEST_KEEP_CLUSTER_LOGS"

_WAIT_FOR_NODES = """
import json, sys, time
import ray
ray.init(address=sys.argv[1], log_to_driver=False, configure_logging=False)
want, deadline = int(sys.argv[2]), time.monotonic() + float(sys.argv[3])
while True:
    alive = sorted(n["NodeManagerAddress"] for n in ray.nodes() if n["Alive"])
    if len(alive) == want or time.monotonic() > deadline:
        break
    time.sleep(0.2)
print(json.dumps(alive))
"""


_PHYSICS_ARGS = """
import json
from robofarm.coordinator.physics import node_resources
from robofarm.worker.stack import current
here = current(native_filter=False)
print(json.dumps(node_resources(here.fingerprint)))
print(",".join(f"{k}={v}" for k, v in here.labels().items()))
"""


def physics_args(venv_bin: Path) -> list[str]:
    """What ``robofarm node`` adds to ``ray start``: the physics of the virtualenv's stack as
    a custom resource and as labels (``coordinator.physics``), asked of that virtualenv."""
    out = subprocess.run(
        [str(venv_bin / "python"), "-c", _PHYSICS_ARGS],
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    resources, labels = out.stdout.strip().splitlines()[-2:]
    return [f"--resources={resources}", f"--labels={labels}"]


@dataclass
class RayNode:
    host: Host
    temp_dir: Path
    log: Path
    proc: subprocess.Popen[bytes]
    dead: bool = False

    @property
    def address(self) -> str:
        return self.host.address


@dataclass
class RayCluster:
    """A Ray head and workers on test hosts of ``network``, all under one token."""

    network: TestNetwork
    port: int = 6379
    num_cpus: int = 1
    object_store_bytes: int = 100 * 1024 * 1024
    extra_env: dict[str, str] = field(default_factory=lambda: dict(FAST_FAILURE_DETECTION))
    start_timeout: float = 60.0
    nodes: dict[str, RayNode] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # Short paths: Ray's Unix sockets live under --temp-dir (108-byte limit).
        self.workdir = Path(tempfile.mkdtemp(prefix=f"rf-{self.network.tag}-", dir="/tmp"))
        self.home = self.workdir / "home"  # empty: no ~/.ray/auth_token to fall back on
        self.home.mkdir()
        self.token = secrets.token_hex(32)
        self.token_path = self.workdir / "auth_token"
        fd = os.open(self.token_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as handle:
            handle.write(self.token)

    def __enter__(self) -> RayCluster:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # -- environment --

    def env(self, *, token: bool = True, **overrides: str | None) -> dict[str, str]:
        """A clean environment for a process of this cluster; ``None`` removes a key."""
        env = {
            "PATH": f"{VENV_BIN}:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin",
            "HOME": str(self.home),
            "LANG": "C.UTF-8",
            "PYTHONUNBUFFERED": "1",
            "RAY_USAGE_STATS_ENABLED": "0",
            "RAY_AUTH_MODE": "token",
            **self.extra_env,
        }
        if token:
            env["RAY_AUTH_TOKEN_PATH"] = str(self.token_path)
        for key, value in overrides.items():
            if value is None:
                env.pop(key, None)
            else:
                env[key] = value
        return env

    @property
    def head(self) -> RayNode:
        return self.nodes["head"]

    @property
    def address(self) -> str:
        return f"{self.head.address}:{self.port}"

    # -- nodes --

    def _start(
        self,
        role: str,
        args: list[str],
        env: dict[str, str | None] | None = None,
        venv_bin: Path = VENV_BIN,
    ) -> RayNode:
        host = self.network.add_host(role)
        if "head" in self.nodes and not self.network.ping(host, self.head.host):
            raise NetnsError(f"{role} cannot ping the head at {self.head.address}")
        temp_dir = self.workdir / role
        temp_dir.mkdir()
        log = self.workdir / f"{role}.log"
        argv = [
            str(venv_bin / "ray"), "start", "--block", *physics_args(venv_bin),
            f"--node-ip-address={host.address}",
            f"--num-cpus={self.num_cpus}",
            f"--temp-dir={temp_dir}",
            f"--object-store-memory={self.object_store_bytes}",
            "--disable-usage-stats",
            *args,
        ]  # fmt: skip
        proc = host.popen(argv, env=self.env(**(env or {})), log=log)
        node = RayNode(host=host, temp_dir=temp_dir, log=log, proc=proc)
        self.nodes[role] = node
        deadline = time.monotonic() + self.start_timeout
        while "Ray runtime started" not in log.read_text(errors="replace"):
            if proc.poll() is not None or time.monotonic() > deadline:
                raise NetnsError(f"ray start on {role} failed:\n{self.log_tail(role)}")
            time.sleep(0.1)
        return node

    def start(self, *, venv_bin: Path = VENV_BIN) -> RayNode:
        """The head node (GCS, no dashboard) on a new host ``head``."""
        head = ["--head", f"--port={self.port}", "--include-dashboard=false"]
        return self._start("head", head, None, venv_bin)

    def add_node(
        self, role: str, *, env: dict[str, str | None] | None = None, venv_bin: Path = VENV_BIN
    ) -> RayNode:
        """A worker node on a new host ``role`` that joins the head over the bridge, run from
        the virtualenv whose ``bin`` is ``venv_bin`` (its physics: ``physics_args``)."""
        return self._start(role, [f"--address={self.address}"], env, venv_bin)

    def kill_node(self, role: str) -> None:
        """SIGKILL the node's process group, then anything else left on its host."""
        node = self.nodes[role]
        with contextlib.suppress(ProcessLookupError):
            os.killpg(node.proc.pid, signal.SIGKILL)
        node.host.kill_all()
        node.proc.wait(timeout=10)
        node.dead = True

    def cut_link(self, role: str) -> None:
        self.nodes[role].host.link_down()

    def ray_log_lines(self, role: str, needle: str, last: int = 10) -> list[str]:
        """The last lines holding ``needle`` (any case) in the Ray logs of node ``role``."""
        found = []
        for path in sorted((self.workdir / role).glob("session_*/logs/*")):
            if path.is_file():
                text = path.read_text(errors="replace")
                found += [
                    f"{path.name}: {line}"
                    for line in text.splitlines()
                    if needle.lower() in line.lower()
                ]
        return found[-last:]

    def log_tail(self, role: str, lines: int = 40) -> str:
        text = self.nodes[role].log.read_text(errors="replace")
        return "\n".join(text.splitlines()[-lines:])

    # -- drivers --

    def driver(
        self,
        code: str,
        *args: str,
        token: bool = True,
        env: dict[str, str | None] | None = None,
        timeout: float = 90,
        host: str = "head",
    ) -> subprocess.CompletedProcess[str]:
        """``python -c code args...`` on a host of the cluster (the head by default)."""
        return self.run(
            [PYTHON, "-c", code, *args], token=token, env=env, timeout=timeout, host=host
        )

    def run(
        self,
        argv: list[str],
        *,
        token: bool = True,
        env: dict[str, str | None] | None = None,
        timeout: float = 90,
        host: str = "head",
    ) -> subprocess.CompletedProcess[str]:
        return self.nodes[host].host.run(
            argv, env=self.env(token=token, **(env or {})), timeout=timeout
        )

    def popen(
        self, argv: list[str], *, log: Path, env: dict[str, str | None] | None = None
    ) -> subprocess.Popen[bytes]:
        """A long-running process on the head host, e.g. a coordinator."""
        return self.head.host.popen(argv, env=self.env(**(env or {})), log=log)

    def wait_for_nodes(self, count: int, timeout: float = 60) -> list[str]:
        """Addresses of the alive nodes, once there are exactly ``count`` (or on timeout)."""
        out = self.driver(_WAIT_FOR_NODES, self.address, str(count), str(timeout))
        if out.returncode != 0:
            raise NetnsError(f"wait_for_nodes: driver failed:\n{out.stderr[-3000:]}")
        alive: list[str] = json.loads(out.stdout.strip().splitlines()[-1])
        return alive

    def close(self) -> None:
        """Kill every node (workers first), reap them and delete the work directory."""
        errors: list[BaseException] = []
        for role in [r for r in self.nodes if r != "head"] + ["head"]:
            node = self.nodes.get(role)
            if node is None:
                continue
            try:
                self.kill_node(role)
            except (NetnsError, OSError, subprocess.SubprocessError) as error:  # go on
                errors.append(error)
        self.nodes.clear()
        keep = os.environ.get(KEEP_LOGS_ENV)
        if keep:  # for a post-mortem: the nodes' logs and the database, no sockets
            shutil.copytree(
                self.workdir,
                Path(keep) / self.workdir.name,
                ignore=shutil.ignore_patterns("sockets", "*.sock", "plasma*"),
                symlinks=True,
                dirs_exist_ok=True,
            )
        shutil.rmtree(self.workdir, ignore_errors=True)
        if errors:
            raise NetnsError(f"teardown: {errors}")


def json_tail(text: str) -> Any:
    """The JSON document at the end of a process's output (after any log lines)."""
    start = text.rfind("\n{")
    return json.loads(text[start + 1 :] if start >= 0 else text)
