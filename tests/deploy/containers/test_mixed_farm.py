"""A mixed farm: the Ray head on this host's venv, a worker in robofarm's image.

Both are installed from requirements.lock, the venv with this host's Python and the image
with Debian's, so they are one physics (the same fingerprint, hence the same Ray resource a
run's tasks ask for) and one Ray cluster (robofarm's cluster environment lets Python patch
releases differ). A run driven across them by a coordinator on the host ends equal to a
single-node run of the same seed, with robots from both.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from robofarm.worker.stack import current, resource_name
from tests.conftest import done_by_node, dump_run_at
from tests.deploy.containers.farm import (
    SEED,
    SETS,
    Images,
    assert_each_robot_once,
    docker,
    free_port,
)
from tests.farm.netns import json_tail

pytestmark = [pytest.mark.container, pytest.mark.slow, pytest.mark.ray]

WORKER = "robofarm-mixed-worker"
NODES = """
import json, ray
ray.init(address="{address}", logging_level="ERROR")
print(json.dumps([[n["NodeManagerHostname"], sorted(n["Resources"])] for n in ray.nodes()
                  if n["Alive"]]))
"""


@dataclass
class Mixed:
    address: str
    env: dict[str, str]
    workdir: Path
    head: subprocess.Popen[bytes]
    worker: str

    def nodes(self) -> list[list[Any]]:
        out = subprocess.run(
            [sys.executable, "-c", NODES.format(address=self.address)],
            env=self.env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert out.returncode == 0, out.stderr[-3000:]
        found: list[list[Any]] = json.loads(out.stdout.strip().splitlines()[-1])
        return found

    def logs(self) -> str:
        head = (self.workdir / "head.log").read_text(errors="replace")[-3000:]
        worker = subprocess.run(
            ["docker", "logs", "--tail", "60", self.worker], capture_output=True, text=True
        )
        return f"--- head\n{head}\n--- worker\n{worker.stdout}{worker.stderr}"


def _gateway() -> str:
    """This host's address on Docker's default bridge: containers reach the head there.
    (``docker network inspect`` leaves the gateway out on a new engine: the bridge's own
    address is the one the host has.)"""
    bridge = docker(
        "network", "inspect", "bridge", "-f", '{{index .Options "com.docker.network.bridge.name"}}'
    ).strip()
    out = subprocess.run(
        ["ip", "-4", "-o", "addr", "show", "dev", bridge or "docker0"],
        capture_output=True,
        text=True,
        check=True,
    )
    addresses = [line.split()[3].split("/")[0] for line in out.stdout.splitlines()]
    assert addresses, f"Docker's bridge {bridge} has no IPv4 address"
    return addresses[0]


@pytest.fixture
def mixed(images: Images) -> Iterator[Mixed]:
    # Short: Ray's socket paths under it must stay within AF_UNIX's 107 bytes.
    workdir = Path(tempfile.mkdtemp(prefix="rf-mixed-", dir="/tmp"))
    os.chmod(workdir, 0o755)
    token = workdir / "ray_token"
    token.write_text(os.urandom(32).hex() + "\n")
    token.chmod(0o644)  # read by the container's user too
    (workdir / "home").mkdir()
    gateway, port = _gateway(), free_port()
    address = f"{gateway}:{port}"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("RAY_", "ROBOFARM_"))}
    env.update(RAY_AUTH_TOKEN_PATH=str(token), HOME=str(workdir / "home"))
    argv = [sys.executable, "-m", "robofarm", "node", "head", "--port", str(port)]
    argv += ["--num-cpus", "1", "--node-ip-address", gateway, "--temp-dir", str(workdir / "r")]
    with (workdir / "head.log").open("wb") as log:
        head = subprocess.Popen(
            argv, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )
    name = f"{WORKER}-{os.getpid()}"
    farm = Mixed(address, env, workdir, head, name)
    try:
        deadline = time.monotonic() + 120
        while "Ray runtime started" not in (workdir / "head.log").read_text(errors="replace"):
            if head.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"the host's head did not start:\n{farm.logs()}")
            time.sleep(0.5)
        docker(
            "run", "-d", "--name", name, "--hostname", WORKER, "--shm-size", "1g",
            "-v", f"{token}:/run/secrets/ray_token:ro",
            "-e", "RAY_AUTH_TOKEN_PATH=/run/secrets/ray_token",
            images.image, "robofarm", "node", "worker", "--address", address, "--num-cpus", "1",
        )  # fmt: skip
        yield farm
    finally:
        docker("rm", "-f", name, check=False)
        if head.poll() is None:
            os.killpg(head.pid, signal.SIGTERM)
            try:
                head.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(head.pid, signal.SIGKILL)
                head.wait()
        shutil.rmtree(workdir, ignore_errors=True)


def test_a_run_across_the_host_and_a_container_equals_a_single_node_run(
    mixed: Mixed, reference: dict[str, Any]
) -> None:
    physics = resource_name(current().fingerprint)
    deadline = time.monotonic() + 180
    while len(nodes := mixed.nodes()) < 2:
        if time.monotonic() > deadline:
            pytest.fail(f"the container did not join: {nodes}\n{mixed.logs()}")
        time.sleep(1)
    assert sorted(host for host, _ in nodes) == sorted([socket.gethostname(), WORKER])
    for host, resources in nodes:
        assert physics in resources, (host, resources)  # one physics on both

    url = f"sqlite:///{mixed.workdir / 'mixed.sqlite'}"
    argv = [sys.executable, "-m", "robofarm", "run", "--seed", str(SEED), "--json"]
    argv += ["--ray-address", mixed.address, "--db", url, *SETS]
    out = subprocess.run(argv, env=mixed.env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, f"{out.stderr[-3000:]}\n{mixed.logs()}"
    run_id = int(json_tail(out.stdout)["run"])
    dump = dump_run_at(url, run_id)
    assert dump == reference
    assert_each_robot_once(url, run_id, dump)
    by_node = done_by_node(url, run_id)
    assert by_node.get(WORKER, 0) > 0 and by_node.get(socket.gethostname(), 0) > 0, by_node
