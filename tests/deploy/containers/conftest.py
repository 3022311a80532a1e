"""Fixtures of the container tests: an engine, the images, and the reference run.

Everything here is package-scoped: the engine (and dockerd, if these tests started it) is
stopped and the host's network put back as soon as the last container test has run, before
tests/farm's network namespaces need the host's FORWARD chain as it was.
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import pytest

from tests.conftest import dump_run_at
from tests.deploy.containers.farm import ROBOTS, SEED, SETS, Images, build_images
from tests.deploy.engine import docker_engine, engine_answers, why_no_engine
from tests.farm.netns import json_tail

STAGE: dict[str, Any] = {}
"""What the stage measured, for the terminal summary: its start, the images' build."""


@pytest.fixture(scope="package")
def engine(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The Docker client's path, with an engine answering it (started here if need be)."""
    reason = why_no_engine()
    if reason:
        pytest.skip(reason)
    STAGE.setdefault("start", time.monotonic())
    STAGE["dockerd"] = "the running engine" if engine_answers() else "dockerd started and stopped"
    log = tmp_path_factory.mktemp("dockerd") / "dockerd.log"
    with docker_engine(log) as docker:
        yield docker
    STAGE["end"] = time.monotonic()


@pytest.fixture(scope="package")
def images(engine: str) -> Images:
    """The bases and robofarm's image, as scripts/images builds them (cached by Docker)."""
    built = build_images()
    STAGE["images"] = built
    return built


@pytest.fixture(scope="package")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The database of an undisturbed single-node ``--local`` run of SEED and CONFIG, in
    this venv (the lock's), to which every farm's run must be equal."""
    url = f"sqlite:///{tmp_path_factory.mktemp('reference') / 'local.sqlite'}"
    argv = [sys.executable, "-m", "robofarm", "run", "--seed", str(SEED), "--local", "--json"]
    out = subprocess.run([*argv, "--db", url, *SETS], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    dump = dump_run_at(url, int(json_tail(out.stdout)["run"]))
    assert len(dump["robots"]) == ROBOTS
    return dump


def pytest_terminal_summary(terminalreporter: Any) -> None:
    """The stage's own lines: the image's size and build time, and the stage's time."""
    if "start" not in STAGE:
        return
    end = STAGE.get("end", time.monotonic())
    terminalreporter.section("containers")
    built: Images | None = STAGE.get("images")
    if built is not None:
        terminalreporter.write_line(built.summary())
    upstream: Images | None = STAGE.get("upstream")
    if upstream is not None:
        terminalreporter.write_line(f"through a registry: {upstream.summary()}")
    terminalreporter.write_line(
        f"container stage: {end - STAGE['start']:.0f} s, on {STAGE['dockerd']}"
    )
