"""The images and a compose farm, driven with the commands docs/cluster.md gives.

``build_images`` runs scripts/images (the bases from Debian's archive where no registry
answers, then robofarm's image). ``ComposeFarm`` is docker-compose.yml in a directory of
its own, with its secrets made by ``openssl`` and its host ports and project name from the
environment, run with the docker-compose CLI: ``COMMANDS`` are the shell lines it runs, in
the order docs/cluster.md's compose section gives them (tests/deploy/test_compose.py holds
the two together).
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tests.conftest import samples_per_robot

ROOT = Path(__file__).resolve().parents[3]
SEED = 23
# Long enough (52 robots, each 3 samples of 5 s under `fast`) to kill a worker mid-run.
CONFIG: dict[str, Any] = {
    "population_size": 4,
    "offspring_size": 4,
    "tournament_size": 2,
    "learning_budget": 3,
    "generations": 12,
    "max_evaluations": None,
    "physics": "fast",
    "duration": 5.0,
}
ROBOTS = CONFIG["population_size"] + CONFIG["generations"] * CONFIG["offspring_size"]
SETS = [f"--set={k}={'null' if v is None else v}" for k, v in CONFIG.items()]

SECRETS = (
    "mkdir -p secrets",
    "openssl rand -hex 32 > secrets/ray_token",
    "openssl rand -hex 24 > secrets/pg_password",
    "openssl rand -hex 32 > secrets/api_token",
)
UP = "docker-compose up -d --scale ray-worker=2"
WORKERS = "docker-compose ps -q ray-worker"
API = "localhost:${ROBOFARM_API_PORT:-8000}"
HEALTH = f"curl -sf {API}/health"
RUN_JSON = "printf 'BODY' > run.json"
REFUSED = (
    f"curl -s -o /dev/null -w '%{{http_code}}' -X POST {API}/runs"
    ' -H "Content-Type: application/json" -d @run.json'
)
LAUNCH = (
    f'curl -sf -X POST {API}/runs -H "Authorization: Bearer $(cat secrets/api_token)"'
    ' -H "Content-Type: application/json" -d @run.json'
)
KILL = "docker kill CONTAINER"
START = "docker start CONTAINER"
RENDER = (
    "docker-compose exec -T ray-head robofarm render --run RUN --robot ROBOT --out /tmp/best.png"
)
COPY = "docker cp $(docker-compose ps -q ray-head):/tmp/best.png best.png"
DOWN = "docker-compose down -v"
COMMANDS = (
    *SECRETS,
    UP,
    WORKERS,
    HEALTH,
    RUN_JSON,
    REFUSED,
    LAUNCH,
    KILL,
    START,
    RENDER,
    COPY,
    DOWN,
)
"""The farm's shell lines, in docs/cluster.md's order (after `eval "$(scripts/images)"`),
each run as it stands but for its PLACEHOLDERS (``fill``)."""
ENVIRONMENT = (
    "COMPOSE_PROJECT_NAME",
    "ROBOFARM_BASE_IMAGE",
    "ROBOFARM_POSTGRES_IMAGE",
    "ROBOFARM_API_PORT",
    "ROBOFARM_POSTGRES_PORT",
)
"""The variables the farm's commands run with (docs/cluster.md names each): a project name
of its own, the bases scripts/images chose (its exports), and two free host ports."""
PLACEHOLDERS = ("BODY", "CONTAINER", "RUN", "ROBOT")
"""The words of ``COMMANDS`` that stand for a value: run.json's body (printf's format, so
no ``%`` or backslash), a container's id, a run's id, a robot's id."""


def fill(command: str, **values: object) -> str:
    """``command`` with its placeholders replaced: ``fill(KILL, CONTAINER=id)``."""
    for word, value in values.items():
        assert word in PLACEHOLDERS and word in command, (word, command)
        command = re.sub(rf"\b{word}\b", str(value).replace("\\", r"\\"), command)
    return command


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


@dataclass(frozen=True)
class Images:
    """What scripts/images built: the base images chosen, the image, its size, the time."""

    base: str
    postgres: str
    image: str
    size: int
    seconds: float
    log: str = ""
    """What scripts/images said on stderr (its progress)."""

    def summary(self) -> str:
        return (
            f"image {self.image}: {self.size / 1e6:.0f} MB on {self.base}, "
            f"scripts/images took {self.seconds:.0f} s (postgres: {self.postgres})"
        )


def build_images(**settings: str) -> Images:
    """Run scripts/images, with ``settings`` added to the environment (ROBOFARM_REGISTRY,
    say); its exports name the bases (AssertionError with its output)."""
    env = {**os.environ, **settings}
    started = time.monotonic()
    out = subprocess.run(
        [str(ROOT / "scripts" / "images")],
        capture_output=True,
        text=True,
        timeout=3000,
        env=env,
    )
    seconds = time.monotonic() - started
    assert out.returncode == 0, f"scripts/images failed:\n{out.stderr[-4000:]}"
    exports = dict(re.findall(r"^export (\w+)=(\S+)$", out.stdout, flags=re.M))
    image = env.get("ROBOFARM_IMAGE", "robofarm:0.1.0")
    size = docker("image", "inspect", "-f", "{{.Size}}", image).strip()
    return Images(
        base=exports["ROBOFARM_BASE_IMAGE"],
        postgres=exports["ROBOFARM_POSTGRES_IMAGE"],
        image=image,
        size=int(size),
        seconds=seconds,
        log=out.stderr,
    )


def docker(*args: str, timeout: float = 120, check: bool = True) -> str:
    """The docker client's output; AssertionError with its stderr when it fails."""
    from tests.deploy.engine import docker_client

    out = subprocess.run([docker_client(), *args], capture_output=True, text=True, timeout=timeout)
    if check:
        assert out.returncode == 0, f"docker {' '.join(args)}:\n{out.stderr[-3000:]}"
    return out.stdout


class ComposeFarm:
    """docker-compose.yml in ``workdir``: its secrets, its ports, its project name."""

    def __init__(self, workdir: Path, images: Images) -> None:
        self.workdir = workdir
        self.project = f"robofarm{os.getpid()}"
        self.api_port = free_port()
        self.postgres_port = free_port()
        shutil.copy(ROOT / "docker-compose.yml", workdir)
        settings = {
            "COMPOSE_PROJECT_NAME": self.project,
            "ROBOFARM_BASE_IMAGE": images.base,
            "ROBOFARM_POSTGRES_IMAGE": images.postgres,
            "ROBOFARM_API_PORT": str(self.api_port),
            "ROBOFARM_POSTGRES_PORT": str(self.postgres_port),
        }
        assert tuple(settings) == ENVIRONMENT
        self.env = {**os.environ, **settings}
        for line in SECRETS:
            self.shell(line)

    def shell(self, line: str, timeout: float = 600) -> str:
        out = subprocess.run(
            ["bash", "-c", line],
            cwd=self.workdir,
            env=self.env,
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        assert out.returncode == 0, f"{line}:\n{out.stdout[-2000:]}\n{out.stderr[-3000:]}"
        return out.stdout

    def compose(self, *args: str, timeout: float = 600) -> str:
        return self.shell(" ".join(["docker-compose", *args]), timeout=timeout)

    def secret(self, name: str) -> str:
        return (self.workdir / "secrets" / name).read_text().strip()

    @property
    def api(self) -> str:
        return f"http://127.0.0.1:{self.api_port}"

    @property
    def database_url(self) -> str:
        """The compose Postgres, through its port published on this host's loopback."""
        password = self.secret("pg_password")
        return f"postgresql+psycopg://robofarm:{password}@127.0.0.1:{self.postgres_port}/robofarm"

    def containers(self, service: str | None = None, *, every: bool = False) -> list[str]:
        """The ids of this project's containers (of one service), running or ``every``."""
        filters = ["--filter", f"label=com.docker.compose.project={self.project}"]
        if service:
            filters += ["--filter", f"label=com.docker.compose.service={service}"]
        return docker("ps", "-q", "--no-trunc", *(["-a"] if every else []), *filters).split()

    def leftovers(self) -> dict[str, list[str]]:
        """The project's containers, networks and volumes that still exist."""
        label = f"label=com.docker.compose.project={self.project}"
        return {
            "containers": self.containers(every=True),
            "networks": docker("network", "ls", "-q", "--filter", label).split(),
            "volumes": docker("volume", "ls", "-q", "--filter", label).split(),
        }

    def logs(self) -> str:
        out = subprocess.run(
            ["docker-compose", "logs", "--no-color", "--tail", "200"],
            cwd=self.workdir,
            env=self.env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        return out.stdout + out.stderr

    def python(self, code: str, service: str = "ray-head") -> str:
        """``code`` run by the image's Python in a running container of ``service``."""
        return self.compose("exec", "-T", service, "python", "-c", _quote(code))


def _quote(text: str) -> str:
    import shlex

    return shlex.quote(text)


def hostname(container: str) -> str:
    return docker("inspect", "-f", "{{.Config.Hostname}}", container).strip()


def evaluating(container: str) -> bool:
    """Whether a Ray worker in ``container`` is running a robot's task right now."""
    return "ray::run_farm_task" in docker("top", container, check=False)


def assert_each_robot_once(url: str, run_id: int, dump: dict[str, Any]) -> None:
    """Every robot done, once: one set of samples each, as many as it was charged."""
    ids = [r["robot_id"] for r in dump["robots"]]
    assert len(ids) == len(set(ids)) == ROBOTS
    assert all(r["status"] == "done" for r in dump["robots"]), "a robot failed or is missing"
    charged = {r["robot_id"]: r["evaluations"] for r in dump["robots"]}
    assert samples_per_robot(url, run_id) == charged
    assert set(charged.values()) == {CONFIG["learning_budget"]}
