"""docker-compose.yml and the Dockerfile, validated without a Docker engine.

``docker-compose config`` (Debian's docker-compose 1.29) parses, merges and validates the
file the way ``docker compose up`` would; the test then checks what the farm depends on.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tomllib
from pathlib import Path
from typing import Any

import pytest
import yaml

from robofarm.cli import build_parser
from robofarm.coordinator.rayenv import CLUSTER_ENV

ROOT = Path(__file__).resolve().parents[2]


def _config(project: Path, **settings: str) -> dict[str, Any]:
    """``docker-compose config`` of a copy of the file, with only ``settings`` of robofarm's
    variables in the environment (the defaults otherwise)."""
    binary = shutil.which("docker-compose")
    if binary is None:
        pytest.fail("docker-compose is not installed: `apt-get install docker-compose` (Debian)")
    shutil.copy(ROOT / "docker-compose.yml", project)
    shutil.copy(ROOT / "Dockerfile", project)
    (project / "secrets").mkdir(exist_ok=True)
    for name in ("ray_token", "pg_password", "api_token"):
        (project / "secrets" / name).write_text("x\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROBOFARM_")}
    out = subprocess.run(
        [binary, "config"],
        cwd=project,
        env={**env, **settings},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    config: dict[str, Any] = yaml.safe_load(out.stdout)
    return config


@pytest.fixture(scope="module")
def compose(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return _config(tmp_path_factory.mktemp("compose"))


def _bytes(size: str | int) -> int:
    """A compose size (``2gb``, ``512m``, or bytes) in bytes."""
    match = re.fullmatch(r"(\d+)\s*([kmg]?)b?", str(size).lower())
    assert match is not None, size
    return int(match.group(1)) * 1024 ** "_kmg".index(match.group(2) or "_")


def test_host_ports_default_to_8000_and_5432_and_come_from_the_environment(
    compose: dict[str, Any], tmp_path: Path
) -> None:
    services = compose["services"]
    assert services["ray-head"]["ports"] == ["127.0.0.1:8000:8000/tcp"]
    assert services["postgres"]["ports"] == ["127.0.0.1:5432:5432/tcp"]
    moved = _config(tmp_path, ROBOFARM_API_PORT="18000", ROBOFARM_POSTGRES_PORT="15432")
    assert moved["services"]["ray-head"]["ports"] == ["127.0.0.1:18000:8000/tcp"]
    assert moved["services"]["postgres"]["ports"] == ["127.0.0.1:15432:5432/tcp"]


def test_rays_object_store_fits_in_shared_memory_by_default_and_as_set(
    compose: dict[str, Any], tmp_path: Path
) -> None:
    """Ray falls back to /tmp unless the store fits in /dev/shm (docs/cluster.md); it asks
    for 95 % of it, so the store must stay below that in every Ray container."""
    sized = _config(tmp_path, ROBOFARM_SHM_SIZE="4gb", ROBOFARM_OBJECT_STORE_BYTES="3000000000")
    for config, store in ((compose, 1_000_000_000), (sized, 3_000_000_000)):
        for name in ("ray-head", "ray-worker"):
            service = config["services"][name]
            env = service["environment"]
            assert int(env["RAY_DEFAULT_OBJECT_STORE_MAX_MEMORY_BYTES"]) == store
            assert store <= 0.95 * _bytes(service["shm_size"]), (name, service["shm_size"])


def test_the_three_services_and_one_image(compose: dict[str, Any]) -> None:
    services = compose["services"]
    assert set(services) == {"postgres", "ray-head", "ray-worker"}
    head, worker = services["ray-head"], services["ray-worker"]
    assert head["image"] == worker["image"]
    assert head["build"] == worker["build"]


def test_postgres_keeps_its_data_and_reports_health(compose: dict[str, Any]) -> None:
    postgres = compose["services"]["postgres"]
    assert any(v.startswith("pgdata:/var/lib/postgresql/data") for v in postgres["volumes"])
    assert "pgdata" in compose["volumes"]
    assert "pg_isready" in " ".join(postgres["healthcheck"]["test"])
    head = compose["services"]["ray-head"]
    assert head["depends_on"]["postgres"]["condition"] == "service_healthy"


def test_workers_scale_and_every_ray_container_has_shm_and_the_settings(
    compose: dict[str, Any],
) -> None:
    worker = compose["services"]["ray-worker"]
    assert "ports" not in worker and "container_name" not in worker  # --scale ray-worker=N
    for name in ("ray-head", "ray-worker"):
        service = compose["services"][name]
        assert service["shm_size"]
        env = service["environment"]
        for key, value in CLUSTER_ENV.items():
            assert env.get(key) == value, f"{name}: {key}"
        assert env["RAY_AUTH_TOKEN_PATH"] == "/run/secrets/ray_token"
        assert {"source": "ray_token"} in service["secrets"]
        assert env["ROBOFARM_DATABASE_PASSWORD_FILE"] == "/run/secrets/pg_password"
        assert "@postgres:5432/" in env["ROBOFARM_DATABASE_URL"]
        assert ":" not in env["ROBOFARM_DATABASE_URL"].split("//")[1].split("@")[0]
    assert set(compose["secrets"]) == {"ray_token", "pg_password", "api_token"}


def test_only_the_head_serves_the_api_and_it_has_a_token(compose: dict[str, Any]) -> None:
    head, worker = compose["services"]["ray-head"], compose["services"]["ray-worker"]
    assert head["environment"]["ROBOFARM_API_TOKEN_FILE"] == "/run/secrets/api_token"
    assert {"source": "api_token"} in head["secrets"]
    assert "ROBOFARM_API_TOKEN_FILE" not in worker["environment"]
    assert {"source": "api_token"} not in worker["secrets"]


def test_published_ports_are_on_loopback_and_rays_are_not_published(
    compose: dict[str, Any],
) -> None:
    for name, service in compose["services"].items():
        for port in service.get("ports", []):
            text = port if isinstance(port, str) else f"{port.get('host_ip')}:{port}"
            assert text.startswith("127.0.0.1:"), f"{name}: {port}"
            assert not re.search(r":6379\b", text), f"{name}: Ray's GCS must stay private"


def test_the_commands_are_robofarms_own(compose: dict[str, Any]) -> None:
    parser = build_parser()
    head = compose["services"]["ray-head"]["command"]
    worker = compose["services"]["ray-worker"]["command"]
    assert head[0] == worker[0] == "robofarm"
    head_args = parser.parse_args(head[1:])
    assert (head_args.role, head_args.serve, head_args.api_host) == ("head", True, "0.0.0.0")
    worker_args = parser.parse_args(worker[1:])
    assert (worker_args.role, worker_args.address) == ("worker", "ray-head:6379")


def test_the_image_holds_every_package_the_project_declares() -> None:
    dockerfile = (ROOT / "Dockerfile").read_text()
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    includes = pyproject["tool"]["setuptools"]["packages"]["find"]["include"]
    packages = [p.rstrip("*") for p in includes if (ROOT / p.rstrip("*")).is_dir()]
    for package in packages:
        assert f"COPY {package} ./{package}" in dockerfile, package
    assert "pip install" in dockerfile


def test_the_cluster_guide_gives_the_commands_the_compose_test_runs() -> None:
    """docs/cluster.md's compose block is, line for line, what tests/deploy/containers runs
    after scripts/images: the same commands in the same order, each placeholder of the test's
    (CONTAINER, RUN, ...) standing for any value in the guide; and the guide names every
    variable the test's commands run with."""
    from tests.deploy.containers.farm import COMMANDS, ENVIRONMENT, PLACEHOLDERS

    guide = (ROOT / "docs" / "cluster.md").read_text(encoding="utf-8")
    section = guide.split("## 3. Docker Compose", 1)[1].split("\n## ", 1)[0]
    block = re.findall(r"```sh\n(.+?)\n```", section, flags=re.S)[0]
    lines = [line.split("  #", 1)[0].strip() for line in block.splitlines()]
    assert lines[0] == 'eval "$(scripts/images)"'
    assert len(lines[1:]) == len(COMMANDS), lines
    for line, command in zip(lines[1:], COMMANDS, strict=True):
        pattern = re.escape(command)
        for word in PLACEHOLDERS:  # one word, or run.json's body within its quotes
            value = "[^']+" if word == "BODY" else r"\\S+"
            pattern = re.sub(rf"\b{word}\b", value, pattern)
        assert re.fullmatch(pattern, line), f"docs/cluster.md: {line!r}, the test: {command!r}"
    intro = section.split("```sh", 1)[0]
    for variable in ENVIRONMENT:
        assert f"`{variable}`" in intro, variable
