"""The compose topology without containers: PostgreSQL, a Ray head running the API and the
coordinator, and a Ray worker node, each started with the very command and environment
that docker-compose.yml gives its service.

Only what a container would supply differs: the database URL names the test server instead
of the ``postgres`` service, the secrets are temporary files instead of ``/run/secrets``,
ports are free ones instead of 6379 and 8000 (PostgreSQL is not the only thing on this
machine), and the worker gets its own hostname (a UTS namespace, as a container has) so
the database can tell which node evaluated which robot.
"""

from __future__ import annotations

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

import httpx
import pytest
import yaml
from sqlalchemy import func, select

from robofarm import db
from robofarm.coordinator.config import build_config
from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.coordinator.runner import Coordinator
from robofarm.db.models import Robot
from tests.conftest import TINY

pytestmark = [pytest.mark.ray, pytest.mark.slow, pytest.mark.postgres]

ROOT = Path(__file__).resolve().parents[2]
VENV_BIN = Path(sys.executable).parent
SEED = 5
CONFIG = {**TINY, "population_size": 6, "offspring_size": 6, "generations": 4, "duration": 3.0}
WORKER_HOSTNAME = "robofarm-topology-worker"


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


def _service(name: str) -> dict[str, Any]:
    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    service: dict[str, Any] = compose["services"][name]
    return service


@dataclass
class Node:
    name: str
    proc: subprocess.Popen[bytes]
    log: Path

    def tail(self, lines: int = 40) -> str:
        return "\n".join(self.log.read_text(errors="replace").splitlines()[-lines:])


class Topology:
    def __init__(self, workdir: Path, database_url: str) -> None:
        self.workdir = workdir
        self.gcs_port = _free_port()
        self.api_port = _free_port()
        self.nodes: list[Node] = []
        token = workdir / "secrets" / "ray_token"
        password = workdir / "secrets" / "pg_password"
        api_token = workdir / "secrets" / "api_token"
        token.parent.mkdir()
        token.write_text(os.urandom(32).hex() + "\n")
        password.write_text("unused-under-trust-auth\n")
        self.api_token = os.urandom(32).hex()
        api_token.write_text(self.api_token + "\n")
        self.secrets = {
            "/run/secrets/ray_token": str(token),
            "/run/secrets/pg_password": str(password),
            "/run/secrets/api_token": str(api_token),
        }
        self.database_url = database_url
        self.home = workdir / "home"
        self.home.mkdir()

    def env(self, service: dict[str, Any]) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if not k.startswith(("RAY_", "ROBOFARM_"))}
        for key, value in service["environment"].items():
            env[key] = self.secrets.get(str(value), str(value))
        env["ROBOFARM_DATABASE_URL"] = self.database_url
        env["HOME"] = str(self.home)
        env["PATH"] = f"{VENV_BIN}:{env.get('PATH', '')}"
        return env

    def start(self, name: str, argv: list[str], env: dict[str, str]) -> Node:
        log = self.workdir / f"{name}.log"
        with log.open("wb") as out:
            proc = subprocess.Popen(
                argv, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
            )
        node = Node(name, proc, log)
        self.nodes.append(node)
        return node

    def start_head(self) -> Node:
        service = _service("ray-head")
        argv = [*service["command"], "--port", str(self.gcs_port)]
        argv += ["--api-port", str(self.api_port), "--temp-dir", str(self.workdir / "ray-head")]
        return self.start("ray-head", argv, self.env(service))

    def start_worker(self) -> Node:
        service = _service("ray-worker")
        argv = [
            f"127.0.0.1:{self.gcs_port}" if a == "ray-head:6379" else a for a in service["command"]
        ]
        argv += ["--num-cpus", "1", "--temp-dir", str(self.workdir / "ray-worker")]
        script = f'hostname {WORKER_HOSTNAME} && exec "$@"'
        wrapped = ["unshare", "--uts", "sh", "-c", script, "sh", *argv]
        return self.start("ray-worker", wrapped, self.env(service))

    def api(self) -> str:
        return f"http://127.0.0.1:{self.api_port}"

    def stop(self) -> None:
        for node in reversed(self.nodes):
            if node.proc.poll() is None:
                os.killpg(node.proc.pid, signal.SIGTERM)
        for node in self.nodes:
            try:
                node.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(node.proc.pid, signal.SIGKILL)
                node.proc.wait()
        _kill_leftovers(str(self.workdir))


def _processes_mentioning(needle: str) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if needle in cmdline and int(entry.name) != os.getpid():
                found.append(int(entry.name))
    return found


def _kill_leftovers(needle: str) -> None:
    for pid in _processes_mentioning(needle):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            continue


@pytest.fixture
def topology(postgres_url: str) -> Iterator[Topology]:
    # Short: Ray's socket paths under it must stay within AF_UNIX's 107 bytes.
    workdir = Path(tempfile.mkdtemp(prefix="rf-topo-", dir="/tmp"))
    topo = Topology(workdir, postgres_url)
    try:
        yield topo
    finally:
        topo.stop()
        shutil.rmtree(workdir, ignore_errors=True)


def _wait_for(predicate: Any, *, timeout: float, what: str, nodes: list[Node]) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        for node in nodes:
            if node.proc.poll() is not None:
                pytest.fail(f"{node.name} exited ({node.proc.returncode}):\n{node.tail()}")
        time.sleep(0.5)
    logs = "\n".join(f"--- {n.name}\n{n.tail()}" for n in nodes)
    pytest.fail(f"timed out waiting for {what}\n{logs}")


def _get(url: str) -> dict[str, Any] | None:
    try:
        response = httpx.get(url, timeout=5)
    except httpx.HTTPError:
        return None
    if response.status_code != 200:
        return None
    body: dict[str, Any] = response.json()
    return body


def _local_dump(url: str) -> dict[str, Any]:
    engine = db.make_engine(url)
    db.migrate(engine)
    sessions = db.session_factory(engine)
    config = build_config(preset="quick", overrides={**CONFIG, "seed": SEED})
    with sessions() as session:
        run_id = db.create_run(session, config=config.model_dump(mode="json"), seed=SEED)
        session.commit()
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(run_id)
    with sessions() as session:
        dump = db.dump_run(session, run_id)
    engine.dispose()
    return dump


def test_the_compose_topology_runs_a_run_launched_through_the_api(
    topology: Topology, tmp_path: Path
) -> None:
    head = topology.start_head()
    _wait_for(lambda: _get(f"{topology.api()}/health"), timeout=120, what="the API", nodes=[head])
    worker = topology.start_worker()
    _wait_for(
        lambda: "Ray runtime started" in worker.log.read_text(errors="replace"),
        timeout=120,
        what="the worker node",
        nodes=[head, worker],
    )
    created = httpx.post(
        f"{topology.api()}/runs",
        json={"preset": "quick", "overrides": CONFIG, "seed": SEED, "name": "topology"},
        headers={"Authorization": f"Bearer {topology.api_token}"},  # the compose API's token
        timeout=10,
    )
    assert created.status_code == 201, created.text
    run_id = created.json()["id"]
    progress = _wait_for(
        lambda: (p := _get(f"{topology.api()}/runs/{run_id}")) and p["status"] == "finished" and p,
        timeout=300,
        what=f"run {run_id} to finish",
        nodes=[head, worker],
    )
    assert progress["generation"] == CONFIG["generations"]

    engine = db.make_engine(topology.database_url)
    try:
        with db.session_factory(engine)() as session:
            by_node = dict(
                session.execute(
                    select(Robot.node, func.count())
                    .where(Robot.run_id == run_id)
                    .group_by(Robot.node)
                ).all()
            )
            dump = db.dump_run(session, run_id)
    finally:
        engine.dispose()
    assert by_node.get(WORKER_HOSTNAME, 0) > 0, by_node  # the worker node did robots
    assert by_node.get(socket.gethostname(), 0) > 0, by_node  # so did the head's one CPU
    assert None not in by_node  # every robot has its result
    local = _local_dump(f"sqlite:///{tmp_path / 'local.sqlite'}")
    assert dump == local  # the farm changes nothing of the results

    # SIGTERM, as `docker compose stop` sends it: every process of the topology ends.
    topology.stop()
    assert head.proc.returncode == 0, head.tail()
    assert worker.proc.returncode == 0, worker.tail()
    assert _processes_mentioning(str(topology.workdir)) == []
