"""A Docker engine for the container tests, and the host left as it was found.

The tests use a running engine as it is. Where none runs but ``dockerd`` is installed and
this is root, they start one and stop that one only, at the end. Starting dockerd changes
the host's network: iptables rules and chains in the filter and nat tables (the FORWARD
policy turned to DROP), ``net.ipv4.ip_forward`` set to 1, a ``docker0`` bridge. The
network-namespace tests (tests/farm) route between veth pairs through FORWARD, so they fail
after a run that leaves those behind; ``HostNetwork`` records all three before the daemon
starts and puts them back once it has stopped.
"""

from __future__ import annotations

import os
import shlex
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

TABLES = ("filter", "nat")
IP_FORWARD = Path("/proc/sys/net/ipv4/ip_forward")
DOCKER_LINKS = ("docker0", "br-", "veth")
"""The links dockerd and its networks create: the default bridge, compose's, their veths."""


def _docker() -> str:
    """The Docker client: ``docker`` on the PATH (any client speaks to a 20.10 engine)."""
    found = shutil.which("docker")
    if found is None:
        raise FileNotFoundError("docker")
    return found


def engine_answers() -> bool:
    try:
        done = subprocess.run(
            [_docker(), "info", "--format", "{{.ServerVersion}}"],
            capture_output=True,
            text=True,
            timeout=30,
        )
    except (FileNotFoundError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


def why_no_engine() -> str | None:
    """None where the tests can have an engine; else one line saying why not."""
    if engine_answers():
        return None
    if shutil.which("docker") is None:
        return "no docker client here (apt-get install docker.io docker-compose debootstrap)"
    if shutil.which("dockerd") is None:
        return "no Docker engine runs and dockerd is not installed (apt-get install docker.io)"
    if os.geteuid() != 0:
        return "no Docker engine runs and starting dockerd needs root"
    if shutil.which("iptables") is None:
        return "no Docker engine runs and dockerd cannot start without iptables"
    return None


def _links() -> set[str]:
    out = subprocess.run(["ip", "-o", "link", "show"], capture_output=True, text=True, check=True)
    return {line.split(":")[1].strip().split("@")[0] for line in out.stdout.splitlines()}


def _rules(table: str) -> list[str]:
    out = subprocess.run(
        ["iptables", "-w", "-t", table, "-S"], capture_output=True, text=True, check=True
    )
    return out.stdout.splitlines()


@dataclass
class HostNetwork:
    """What dockerd changes on the host, as it was: each table's rules (``iptables -S``,
    policies included), IP forwarding, and the network links."""

    rules: dict[str, list[str]] = field(default_factory=dict)
    ip_forward: str = ""
    links: set[str] = field(default_factory=set)

    @classmethod
    def record(cls) -> HostNetwork:
        return cls(
            rules={table: _rules(table) for table in TABLES},
            ip_forward=IP_FORWARD.read_text().strip(),
            links=_links(),
        )

    def restore(self) -> list[str]:
        """Put the recorded state back; returns what still differs (nothing, normally)."""
        for table, lines in self.rules.items():
            if _rules(table) == lines:
                continue
            iptables = ["iptables", "-w", "-t", table]
            subprocess.run([*iptables, "-F"], check=True)
            subprocess.run([*iptables, "-X"], check=True)
            for line in lines:  # -P CHAIN POLICY, -N CHAIN, -A CHAIN RULE...: replayed in order
                subprocess.run([*iptables, *shlex.split(line)], check=True)
        IP_FORWARD.write_text(self.ip_forward + "\n")
        for link in sorted(_links() - self.links):
            if link.startswith(DOCKER_LINKS):
                subprocess.run(["ip", "link", "delete", link], check=False)
        return self.differences()

    def differences(self) -> list[str]:
        now = HostNetwork.record()
        found = [f"iptables -t {t}" for t in TABLES if now.rules[t] != self.rules[t]]
        if now.ip_forward != self.ip_forward:
            found.append(f"ip_forward {self.ip_forward} -> {now.ip_forward}")
        found += [f"link {name}" for name in sorted(now.links - self.links)]
        return found


@contextmanager
def docker_engine(log: Path) -> Iterator[str]:
    """A Docker engine for the block; yields the client's path. An engine already running
    is used as it is and left running; otherwise dockerd is started here, and stopped at
    the end, and the host's network put back as it was (RuntimeError if it cannot be)."""
    docker = _docker()
    if engine_answers():
        yield docker
        return
    before = HostNetwork.record()
    with log.open("ab") as out:
        daemon = subprocess.Popen(
            ["dockerd"], stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
    try:
        deadline = time.monotonic() + 60
        while not engine_answers():
            if daemon.poll() is not None or time.monotonic() > deadline:
                tail = "\n".join(log.read_text(errors="replace").splitlines()[-20:])
                raise RuntimeError(f"dockerd did not start:\n{tail}")
            time.sleep(0.5)
        yield docker
    finally:
        if daemon.poll() is None:
            daemon.send_signal(signal.SIGTERM)
            try:
                daemon.wait(timeout=60)
            except subprocess.TimeoutExpired:
                daemon.kill()
                daemon.wait()
        left = before.restore()
        if left:
            raise RuntimeError(f"the host's network differs after dockerd: {', '.join(left)}")
