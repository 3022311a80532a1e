"""docker-compose.yml for real: PostgreSQL, the Ray head with the API and a coordinator, and
two worker containers, built by scripts/images and run by the docker-compose CLI.

A run launched through the API with the token is stored in the compose Postgres; one
worker container is killed (``docker kill``) while it evaluates a robot and started
again; the run ends with every robot done once and a database equal to an undisturbed
single-node run's of the same seed. Then the image draws the run's best robot, and
``docker-compose down -v`` leaves no container, network or volume. The engine fixture puts
the host's network back as it was (tests/deploy/engine.py).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

import httpx
import pytest
from PIL import Image

from tests.conftest import done_by_node, dump_run_at
from tests.deploy.containers.farm import (
    CONFIG,
    COPY,
    DOWN,
    HEALTH,
    KILL,
    LAUNCH,
    REFUSED,
    RENDER,
    ROBOTS,
    RUN_JSON,
    SEED,
    START,
    UP,
    WORKERS,
    ComposeFarm,
    Images,
    assert_each_robot_once,
    docker,
    evaluating,
    fill,
    hostname,
)

pytestmark = [pytest.mark.container, pytest.mark.slow]

T = TypeVar("T")
NODES = """
import json, ray
ray.init(address="auto", logging_level="ERROR")
print("alive:", json.dumps(sorted(n["NodeManagerHostname"] for n in ray.nodes() if n["Alive"])))
"""


def _wait(what: str, probe: Callable[[], T | None], farm: ComposeFarm, timeout: float) -> T:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = probe()
        if value:
            return value
        time.sleep(0.5)
    pytest.fail(f"timed out after {timeout:.0f} s waiting for {what}\n{farm.logs()[-6000:]}")


def _get(url: str, token: str | None = None) -> Any:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    try:
        response = httpx.get(url, timeout=5, headers=headers)
    except httpx.HTTPError:
        return None
    return response.json() if response.status_code == 200 else None


def _alive_nodes(farm: ComposeFarm) -> list[str]:
    """The hostnames of the cluster's live nodes. Ray may print warnings around them (a
    node marked dead, e.g. the killed worker's: "raylet has lagging heartbeats ..."), so
    the line is found by its prefix, not by its place."""
    lines = farm.python(NODES).splitlines()
    found = [line.removeprefix("alive: ") for line in lines if line.startswith("alive: ")]
    assert len(found) == 1, lines
    names: list[str] = json.loads(found[0])
    return names


@pytest.fixture(scope="module")
def farm(images: Images, tmp_path_factory: pytest.TempPathFactory) -> Iterator[ComposeFarm]:
    farm = ComposeFarm(tmp_path_factory.mktemp("compose"), images)
    try:
        farm.shell(UP)
        yield farm
    finally:
        if farm.containers(every=True):
            farm.shell(DOWN)  # also after a failure, so no container outlives the test


def test_a_run_through_the_api_survives_a_killed_worker_container(
    farm: ComposeFarm, reference: dict[str, Any]
) -> None:
    workers = farm.shell(WORKERS).split()
    assert len(workers) == 2 and sorted(workers) == sorted(farm.containers("ray-worker")), workers
    _wait("the API", lambda: _get(f"{farm.api}/health"), farm, timeout=240)
    assert json.loads(farm.shell(HEALTH))["status"] == "ok"
    expected = sorted(["ray-head", *(hostname(w) for w in workers)])
    _wait("three Ray nodes", lambda: _alive_nodes(farm) == expected, farm, timeout=180)

    body = json.dumps({"preset": "quick", "overrides": CONFIG, "seed": SEED, "name": "compose"})
    assert not set("%\\'") & set(body), body  # printf's format, in single quotes
    farm.shell(fill(RUN_JSON, BODY=body))
    assert json.loads((farm.workdir / "run.json").read_text()) == json.loads(body)
    assert farm.shell(REFUSED) == "401"  # changes need the token
    run_id = json.loads(farm.shell(LAUNCH))["id"]  # with the token: 201

    victim = workers[0]
    victim_host = hostname(victim)
    counts = _wait(
        "a robot from the first worker container and another under way there",
        lambda: (
            (c := done_by_node(farm.database_url, run_id)).get(victim_host, 0) >= 1
            and evaluating(victim)
            and c
        ),
        farm,
        timeout=300,
    )
    assert sum(counts.values()) < ROBOTS - 4, f"too late to disturb the run: {counts}"
    started = docker("inspect", "-f", "{{.State.StartedAt}}", victim)
    farm.shell(fill(KILL, CONTAINER=victim))  # SIGKILL, a robot half done: Ray runs it again
    farm.shell(fill(START, CONTAINER=victim))
    assert docker("inspect", "-f", "{{.State.StartedAt}}", victim) != started  # a new life

    progress = _wait(
        f"run {run_id} to finish",
        lambda: (p := _get(f"{farm.api}/runs/{run_id}")) and p["status"] == "finished" and p,
        farm,
        timeout=900,
    )
    assert progress["generation"] == CONFIG["generations"]
    dump = dump_run_at(farm.database_url, run_id)
    assert dump == reference  # the same seed, the same database: nothing lost, nothing added
    assert_each_robot_once(farm.database_url, run_id, dump)
    by_node = done_by_node(farm.database_url, run_id)
    assert set(by_node) <= set(expected) and victim_host in by_node, by_node
    back = "the restarted worker back in the cluster"
    _wait(back, lambda: _alive_nodes(farm) == expected, farm, timeout=180)

    # The image draws the run's best robot, with its learned controller (EGL, headless).
    best = max(dump["robots"], key=lambda r: r["fitness"])["robot_id"]
    farm.shell(fill(RENDER, RUN=run_id, ROBOT=best))
    farm.shell(COPY)
    picture = farm.workdir / "best.png"
    with Image.open(picture) as drawn:
        assert (drawn.format, drawn.size) == ("PNG", (640, 480))
        colours = drawn.convert("RGB").getcolors(maxcolors=640 * 480) or []
    assert len(colours) >= 20, f"{len(colours)} colours: not a robot on the terrain"

    # Ray's object store stayed in shared memory: no fallback to /tmp, on any node.
    logs = farm.logs()
    assert "instead of /dev/shm" not in logs, logs[-4000:]

    farm.shell(DOWN)
    assert farm.leftovers() == {"containers": [], "networks": [], "volumes": []}
