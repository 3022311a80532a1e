"""One physics per run on a real farm whose nodes were installed with different MuJoCos.

The second environment is the lock with MuJoCo 4.0.0 instead of the locked 4.0.1
(``tests/run`` makes it once, in ``.cache/``): other physics, as a node installed on
another day would be. A run created under the lock sends its tasks only to nodes with its
fingerprint; with none, it makes no progress and says why; resuming it from the other
environment is refused.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from robofarm import db
from robofarm.worker.stack import current_fingerprint
from tests.conftest import TINY, dump_run_at, run_row_at
from tests.farm.netns import PROJECT, PYTHON, RayCluster, json_tail

pytestmark = [pytest.mark.ray, pytest.mark.slow]

OTHER_BIN = PROJECT / ".cache" / "venv-mujoco-4.0.0" / "bin"
SEED = 5
CONFIG = {**TINY, "duration": 3.0}
SETS = [f"--set={k}={'null' if v is None else v}" for k, v in CONFIG.items()]


@pytest.fixture(scope="module")
def other_bin() -> Path:
    if not (OTHER_BIN / "python").exists():
        pytest.fail(f"{OTHER_BIN.parent} is missing: tests/run makes it (MuJoCo 4.0.0)")
    return OTHER_BIN


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The same run evaluated in this process, under the lock (no Ray)."""
    url = f"sqlite:///{tmp_path_factory.mktemp('reference') / 'local.sqlite'}"
    argv = [sys.executable, "-m", "robofarm", "run", "--seed", str(SEED), "--local", "--json"]
    out = subprocess.run([*argv, "--db", url, *SETS], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return dump_run_at(url, int(json_tail(out.stdout)["run"]))


def _queue(cluster: RayCluster, url: str) -> int:
    argv = [PYTHON, "-m", "robofarm", "run", "--queue-only", "--seed", str(SEED), "--db", url]
    out = cluster.run([*argv, *SETS], timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]
    return int(out.stdout.strip().splitlines()[-1])


def _resume(cluster: RayCluster, url: str, run_id: int, log: Path) -> subprocess.Popen[bytes]:
    argv = [PYTHON, "-m", "robofarm", "resume", str(run_id), "--json"]
    return cluster.popen([*argv, "--ray-address", cluster.address, "--db", url], log=log)


def test_the_other_environment_is_other_physics_with_the_filter_off(other_bin: Path) -> None:
    code = "from robofarm.worker import collision, stack; print(collision.install().active)"
    code += "; print(stack.current_fingerprint())"
    out = subprocess.run(
        [str(other_bin / "python"), "-W", "always", "-c", code],
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    active, fingerprint = out.stdout.split()
    assert active == "False" and fingerprint != current_fingerprint()
    warned = [line for line in out.stderr.splitlines() if "native collision filter is off" in line]
    assert len(warned) == 1 and "MuJoCo 4.0.0" in warned[0], out.stderr


def test_tasks_land_only_on_the_matching_node_and_the_run_is_the_single_node_one(
    network: Any, other_bin: Path, reference: dict[str, Any]
) -> None:
    with RayCluster(network) as cluster:
        cluster.start()  # the lock's physics
        cluster.add_node("w1", venv_bin=other_bin)  # other physics: never gets a task
        assert len(cluster.wait_for_nodes(2)) == 2
        url = f"sqlite:///{cluster.workdir / 'farm.sqlite'}"
        run_id = _queue(cluster, url)
        log = cluster.workdir / "coordinator.log"
        proc = _resume(cluster, url, run_id, log)
        assert proc.wait(timeout=300) == 0, log.read_text(errors="replace")[-3000:]
        dump = dump_run_at(url, run_id)
        assert dump == reference
        engine = db.make_engine(url)
        try:
            with db.session_factory(engine)() as session:
                robots = db.robots_of_generation(session, run_id, 0)
                robots += db.robots_of_generation(session, run_id, 1)
        finally:
            engine.dispose()
        assert {r.node for r in robots} == {cluster.head.host.netns}
        assert {r.fingerprint for r in robots} == {run_row_at(url, run_id).fingerprint}


def test_with_only_other_physics_the_run_waits_says_why_then_goes_on(
    network: Any, other_bin: Path, reference: dict[str, Any]
) -> None:
    with RayCluster(network) as cluster:
        cluster.start(venv_bin=other_bin)  # the only node: MuJoCo 4.0.0
        url = f"sqlite:///{cluster.workdir / 'farm.sqlite'}"
        run_id = _queue(cluster, url)  # created under the lock: 4.0.1
        log = cluster.workdir / "coordinator.log"
        proc = _resume(cluster, url, run_id, log)
        try:
            deadline = time.monotonic() + 90
            while run_row_at(url, run_id).waiting is None:
                assert proc.poll() is None, log.read_text(errors="replace")[-3000:]
                assert time.monotonic() < deadline, log.read_text(errors="replace")[-3000:]
                time.sleep(0.5)
            waiting = run_row_at(url, run_id).waiting
            assert waiting is not None and "mujoco 4.0.1 -> 4.0.0" in waiting, waiting
            assert "\n" not in waiting
            assert "no node of the farm has this run's physics" in log.read_text(errors="replace")
            time.sleep(5)  # and it stays so: nothing evaluated, nothing failed
            assert dump_run_at(url, run_id)["robots"] == [] or all(
                r["status"] == "pending" for r in dump_run_at(url, run_id)["robots"]
            )
            assert proc.poll() is None and run_row_at(url, run_id).status == "running"

            cluster.add_node("w1")  # a node installed from the lock joins
            assert proc.wait(timeout=300) == 0, log.read_text(errors="replace")[-3000:]
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
        assert dump_run_at(url, run_id) == reference
        assert run_row_at(url, run_id).waiting is None


def test_resume_under_other_physics_is_refused_naming_each_package(
    tmp_path: Path, other_bin: Path
) -> None:
    url = f"sqlite:///{tmp_path / 'runs.sqlite'}"
    argv = [sys.executable, "-m", "robofarm", "run", "--queue-only", "--db", url, *SETS]
    created = subprocess.run(argv, capture_output=True, text=True, timeout=120, check=True)
    run_id = created.stdout.strip().splitlines()[-1]
    out = subprocess.run(
        [str(other_bin / "robofarm"), "resume", run_id, "--local", "--db", url],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 2, out.stderr
    message = out.stderr.strip().splitlines()[-1]
    assert "mujoco 4.0.1 -> 4.0.0" in message and "recorded under physics" in message
    assert "Traceback" not in out.stderr
    assert run_row_at(url, int(run_id)).generation == -1  # nothing evaluated


def test_recheck_under_other_physics_says_so_instead_of_failing(
    tmp_path: Path, other_bin: Path
) -> None:
    url = f"sqlite:///{tmp_path / 'runs.sqlite'}"
    tiny = [*SETS[:-2], "--set=generations=1", "--set=duration=1"]
    argv = [sys.executable, "-m", "robofarm", "run", "--local", "--seed", "2", "--db", url, *tiny]
    subprocess.run(argv, capture_output=True, text=True, timeout=300, check=True)
    recheck = [str(other_bin / "robofarm"), "recheck", "1", "--top", "2", "--db", url]
    report = subprocess.run(
        [*recheck, "--json"], capture_output=True, text=True, timeout=300, check=True
    )  # fmt: skip
    other = json_tail(report.stdout)["other_physics"]
    assert other is not None and "mujoco 4.0.1 -> 4.0.0" in other
    text = subprocess.run(recheck, capture_output=True, text=True, timeout=300, check=True).stdout
    assert "NO: the simulator has changed" not in text
    if not json_tail(report.stdout)["all_reproduced"]:
        assert "other physics, not expected to" in text
