"""A Docker engine for the container tests, and the host left as it was found.

The tests use a running engine as it is, and leave it running. Where none runs but
``dockerd`` is installed and this is root, they start one, stop that one only at the end,
and put back what it changed on the host. Starting dockerd changes the host's network:
rules and chains in iptables' filter and nat tables (the FORWARD policy turned to DROP),
``net.ipv4.ip_forward`` set to 1, the bridge netfilter switches, and a ``docker0`` bridge
(compose adds ``br-*`` bridges and ``veth*`` pairs). The network-namespace tests
(tests/farm) route between veth pairs through FORWARD, so they fail after a run that leaves
those behind; ``HostNetwork`` records all of it before the daemon starts and puts it back
once the daemon has stopped, so the two kinds of test pass in either order.

``python -m tests.deploy.engine COMMAND...`` runs one command with such an engine (the
images script by hand, for instance) and restores the host the same way.
"""

from __future__ import annotations

import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

TABLES = ("filter", "nat")
IPTABLES = ("iptables", "ip6tables")
SYSCTLS = (
    Path("/proc/sys/net/ipv4/ip_forward"),
    Path("/proc/sys/net/bridge/bridge-nf-call-iptables"),
    Path("/proc/sys/net/bridge/bridge-nf-call-ip6tables"),
)
DOCKER_MOUNTS = "/run/docker/"
"""Where dockerd bind-mounts network namespaces (``/run/docker/netns/default``)."""
DOCKER_LINKS = ("docker0", "br-", "veth")
"""The links dockerd and its networks create: the default bridge, compose's, their veths."""
START_TIMEOUT = 90.0


class EngineError(RuntimeError):
    """No engine could be had, or the host could not be put back as it was."""


def docker_client() -> str:
    """The Docker client of Debian's docker.io (its engine's own version) where installed,
    else any ``docker`` on the PATH (a newer client negotiates the engine's API version)."""
    for candidate in ("/usr/bin/docker", shutil.which("docker")):
        if candidate and os.access(candidate, os.X_OK):
            return candidate
    raise EngineError("no docker client (apt-get install docker.io)")


def engine_answers() -> bool:
    try:
        done = subprocess.run(
            [docker_client(), "info", "--format", "{{.ServerVersion}}"],
            capture_output=True,
            text=True,
            timeout=30,
        )
    except (EngineError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


def why_no_engine() -> str | None:
    """None where the tests can have an engine; else one line saying why not."""
    if engine_answers():
        return None
    needed = {
        "docker": "docker.io",
        "dockerd": "docker.io",
        "docker-compose": "docker-compose",
        "iptables": "iptables",
    }
    missing = sorted({pkg for tool, pkg in needed.items() if shutil.which(tool) is None})
    if missing:
        return f"no Docker engine runs and none can start (apt-get install {' '.join(missing)})"
    if os.geteuid() != 0:
        return "no Docker engine runs, and starting dockerd needs root"
    return None


def _links() -> set[str]:
    out = subprocess.run(["ip", "-o", "link", "show"], capture_output=True, text=True, check=True)
    return {line.split(":")[1].strip().split("@")[0] for line in out.stdout.splitlines()}


def _rules(binary: str, table: str) -> list[str]:
    out = subprocess.run(
        [binary, "-w", "-t", table, "-S"], capture_output=True, text=True, check=False
    )
    return out.stdout.splitlines() if out.returncode == 0 else []


def _mounts() -> set[str]:
    with open("/proc/mounts", encoding="utf-8") as mounts:
        return {line.split()[1] for line in mounts if line.split()[1].startswith(DOCKER_MOUNTS)}


def _sysctls() -> dict[Path, str]:
    return {path: path.read_text().strip() for path in SYSCTLS if path.exists()}


@dataclass
class HostNetwork:
    """What dockerd changes on the host, as it was: each table's rules (``iptables -S``,
    policies included, IPv4 and IPv6), the forwarding and bridge-netfilter switches, and
    the network links, and dockerd's namespace mounts."""

    rules: dict[tuple[str, str], list[str]] = field(default_factory=dict)
    sysctls: dict[Path, str] = field(default_factory=dict)
    links: set[str] = field(default_factory=set)
    mounts: set[str] = field(default_factory=set)

    @classmethod
    def record(cls) -> HostNetwork:
        binaries = [b for b in IPTABLES if shutil.which(b)]
        return cls(
            rules={(b, t): _rules(b, t) for b in binaries for t in TABLES},
            sysctls=_sysctls(),
            links=_links(),
            mounts=_mounts(),
        )

    def restore(self) -> list[str]:
        """Put the recorded state back; returns what still differs (nothing, normally)."""
        for mount in sorted(_mounts() - self.mounts, reverse=True):
            subprocess.run(["umount", mount], check=False, capture_output=True)
        for link in sorted(_links() - self.links):
            if link.startswith(DOCKER_LINKS):
                subprocess.run(["ip", "link", "delete", link], check=False, capture_output=True)
        for (binary, table), lines in self.rules.items():
            if _rules(binary, table) == lines:
                continue
            command = [binary, "-w", "-t", table]
            subprocess.run([*command, "-F"], check=True)
            subprocess.run([*command, "-X"], check=True)
            for line in lines:  # -P CHAIN POLICY, -N CHAIN, -A CHAIN RULE...: replayed in order
                subprocess.run([*command, *shlex.split(line)], check=True)
        for path in SYSCTLS:
            if path in self.sysctls:
                path.write_text(self.sysctls[path] + "\n")
            elif path.exists() and path.name.startswith("bridge-nf"):
                path.write_text("0\n")  # br_netfilter loaded by dockerd: bridges unfiltered again
        return self.differences()

    def differences(self) -> list[str]:
        now = HostNetwork.record()
        found = [f"{b} -t {t}" for (b, t), lines in self.rules.items() if now.rules[b, t] != lines]
        for path, value in self.sysctls.items():
            if now.sysctls.get(path) != value:
                found.append(f"{path.name} {value} -> {now.sysctls.get(path)}")
        found += [f"link {name}" for name in sorted(now.links - self.links)]
        found += [f"mount {path}" for path in sorted(now.mounts - self.mounts)]
        return found


def _stop(daemon: subprocess.Popen[bytes]) -> None:
    if daemon.poll() is None:
        daemon.send_signal(signal.SIGTERM)
        try:
            daemon.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(daemon.pid, signal.SIGKILL)
            daemon.wait()


@contextmanager
def docker_engine(log: Path) -> Iterator[str]:
    """A Docker engine for the block; yields the client's path. An engine already running
    is used as it is and left running; otherwise dockerd is started here (its output in
    ``log``), stopped at the end, and the host's network put back as it was (EngineError
    if it cannot be)."""
    docker = docker_client()
    if engine_answers():
        yield docker
        return
    reason = why_no_engine()
    if reason:
        raise EngineError(reason)
    before = HostNetwork.record()
    with log.open("ab") as out:
        daemon = subprocess.Popen(
            ["dockerd"], stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
    try:
        deadline = time.monotonic() + START_TIMEOUT
        while not engine_answers():
            if daemon.poll() is not None or time.monotonic() > deadline:
                tail = "\n".join(log.read_text(errors="replace").splitlines()[-20:])
                raise EngineError(f"dockerd did not start:\n{tail}")
            time.sleep(0.5)
        yield docker
    finally:
        _stop(daemon)
        left = before.restore()
        if left:
            raise EngineError(f"the host's network differs after dockerd: {', '.join(left)}")


def main(argv: list[str]) -> int:
    """Run ``argv`` with an engine (started and stopped here if none runs)."""
    if not argv:
        print("usage: python -m tests.deploy.engine COMMAND [ARG...]", file=sys.stderr)
        return 2
    with docker_engine(Path("/tmp/robofarm-dockerd.log")):
        return subprocess.run(argv, check=False).returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
