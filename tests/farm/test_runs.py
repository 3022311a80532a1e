"""robofarm runs across a real Ray cluster whose nodes come and go.

The coordinator (``robofarm resume --ray-address``, a Ray driver) runs on the head host;
the nodes are test hosts in network namespaces (``tests/farm/netns.py``). A node that
joins during a run gets work; a node that is killed, or whose link is cut, loses
nothing: the run ends with every robot done exactly once and a database equal to that
of an undisturbed ``--local`` run of the same seed.
"""

from __future__ import annotations

import subprocess
import sys
import time
from typing import Any

import pytest

from tests.conftest import done_by_node, dump_run_at, samples_per_robot
from tests.farm.netns import PYTHON, Host, RayCluster, json_tail

pytestmark = [pytest.mark.ray, pytest.mark.slow]

SEED = 11
# Long enough (68 robots of ~0.5 s each) to disturb a node halfway through.
CONFIG = {
    "population_size": 4,
    "offspring_size": 4,
    "tournament_size": 2,
    "learning_budget": 3,
    "generations": 16,
    "max_evaluations": None,
    "physics": "fast",
    "duration": 5.0,
}
ROBOTS = CONFIG["population_size"] + CONFIG["generations"] * CONFIG["offspring_size"]  # type: ignore[operator]
SETS = [f"--set={k}={'null' if v is None else v}" for k, v in CONFIG.items()]


def _robofarm(cluster: RayCluster, *args: str, timeout: float = 60) -> str:
    out = cluster.run([PYTHON, "-m", "robofarm", *args], timeout=timeout)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The database of an undisturbed ``--local`` run of SEED and CONFIG (no Ray, no network)."""
    url = f"sqlite:///{tmp_path_factory.mktemp('reference') / 'local.sqlite'}"
    argv = [sys.executable, "-m", "robofarm", "run", "--seed", str(SEED), "--local", "--json"]
    argv += ["--db", url, *SETS]
    out = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    dump = dump_run_at(url, int(json_tail(out.stdout)["run"]))
    assert len(dump["robots"]) == ROBOTS
    return dump


class _Run:
    """A robofarm run driven by a coordinator on the head host over the cluster."""

    def __init__(self, cluster: RayCluster) -> None:
        self.cluster = cluster
        self.url = f"sqlite:///{cluster.workdir / 'farm.sqlite'}"
        created = _robofarm(
            cluster, "run", "--queue-only", "--seed", str(SEED), "--db", self.url, *SETS
        )
        self.run_id = int(created.strip())
        self.log = cluster.workdir / "coordinator.log"
        argv = [PYTHON, "-m", "robofarm", "resume", str(self.run_id), "--json"]
        argv += ["--ray-address", cluster.address, "--db", self.url]
        self.proc = cluster.popen(argv, log=self.log)

    def done_by_node(self) -> dict[str | None, int]:
        return done_by_node(self.url, self.run_id)

    def wait_until(self, what: str, predicate: Any, timeout: float = 90) -> dict[str | None, int]:
        deadline = time.monotonic() + timeout
        while True:
            counts = self.done_by_node()
            if predicate(counts):
                return counts
            if self.proc.poll() is not None:
                pytest.fail(f"the run ended before {what}: {counts}\n{self.tail()}")
            if time.monotonic() > deadline:
                pytest.fail(f"timed out waiting for {what}: {counts}\n{self.tail()}")
            time.sleep(0.05)

    def finish(self, timeout: float = 120) -> dict[str, Any]:
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pytest.fail(f"the run did not finish in {timeout}s\n{self.tail()}")
        assert code == 0, self.tail()
        return dump_run_at(self.url, self.run_id)

    def tail(self) -> str:
        """The coordinator's last words, and what the head's logs say about dead nodes."""
        lines = self.log.read_text(errors="replace").splitlines()[-60:]
        return "\n".join(
            [
                *lines,
                "head's logs on health checks:",
                *self.cluster.ray_log_lines("head", "health check"),
            ]
        )


def _evaluating(host: Host) -> bool:
    """Whether a Ray worker on ``host`` is running a robot's task right now."""
    return any(title.startswith("ray::run_farm_task") for title in host.process_titles())


def _assert_each_robot_once(run: _Run, dump: dict[str, Any]) -> None:
    ids = [r["robot_id"] for r in dump["robots"]]
    assert len(ids) == len(set(ids)) == ROBOTS
    assert all(r["status"] == "done" for r in dump["robots"]), "a robot failed or is missing"
    # One result per robot: one set of samples, one row per evaluation charged (a body without
    # joints to learn included: docs/schema.md).
    samples = samples_per_robot(run.url, run.run_id)
    charged = {r["robot_id"]: r["evaluations"] for r in dump["robots"]}
    assert samples == charged
    assert set(charged.values()) == {CONFIG["learning_budget"]}


def test_a_node_that_joins_gets_work_and_a_killed_node_loses_nothing(
    make_cluster: Any, reference: dict[str, Any]
) -> None:
    cluster: RayCluster = make_cluster(workers=0)
    run = _Run(cluster)
    run.wait_until("the head's first robot", lambda c: sum(c.values()) >= 1)
    cluster.add_node("w1")
    host = cluster.nodes["w1"].host
    worker = host.netns
    counts = run.wait_until(
        "a robot from the new node and another under way",
        lambda c: c.get(worker, 0) >= 1 and _evaluating(host),
    )
    assert sum(counts.values()) < ROBOTS - 4, f"too late to disturb the run: {counts}"
    cluster.kill_node("w1")  # with a robot half done: Ray must run it again elsewhere
    dump = run.finish()
    assert dump == reference
    _assert_each_robot_once(run, dump)
    by_node = run.done_by_node()
    assert set(by_node) == {cluster.head.host.netns, worker}, by_node
    assert cluster.wait_for_nodes(1) == [cluster.head.address]


def test_a_node_whose_link_is_cut_loses_nothing(
    make_cluster: Any, reference: dict[str, Any]
) -> None:
    cluster: RayCluster = make_cluster(workers=1)
    run = _Run(cluster)
    host = cluster.nodes["w1"].host
    worker = host.netns
    counts = run.wait_until(
        "a robot from the worker and another under way",
        lambda c: c.get(worker, 0) >= 1 and _evaluating(host),
    )
    assert sum(counts.values()) < ROBOTS - 4, f"too late to disturb the run: {counts}"
    cluster.cut_link("w1")  # the node lives on, its robot's result can never arrive
    dump = run.finish()
    assert dump == reference
    _assert_each_robot_once(run, dump)
    assert cluster.wait_for_nodes(1) == [cluster.head.address]
