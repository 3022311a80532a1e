"""Fixtures: a private test network and Ray clusters on it, torn down whatever happens."""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable, Iterator

import pytest

from tests.farm.netns import RayCluster, TestNetwork


def _require_namespaces() -> None:
    missing = [tool for tool in ("ip", "unshare", "hostname") if shutil.which(tool) is None]
    if os.geteuid() != 0 or missing:
        pytest.fail(
            "tests/farm need root (network namespaces) and iproute2 + util-linux"
            + (f"; missing: {', '.join(missing)}" if missing else "; not running as root")
        )


@pytest.fixture
def network() -> Iterator[TestNetwork]:
    _require_namespaces()
    with TestNetwork() as net:
        yield net


@pytest.fixture
def make_cluster(network: TestNetwork) -> Iterator[Callable[..., RayCluster]]:
    """``make_cluster(workers=N)``: a head and N workers, all alive; closed at teardown."""
    clusters: list[RayCluster] = []

    def make(*, workers: int = 1) -> RayCluster:
        cluster = RayCluster(network)
        clusters.append(cluster)
        cluster.start()
        for n in range(1, workers + 1):
            cluster.add_node(f"w{n}")
        alive = cluster.wait_for_nodes(1 + workers)
        assert len(alive) == 1 + workers, f"cluster did not form: {alive}"
        return cluster

    try:
        yield make
    finally:
        for cluster in clusters:
            cluster.close()  # before the network's close deletes the namespaces


@pytest.fixture(scope="module")
def two_nodes() -> Iterator[RayCluster]:
    """One head and one worker, shared by the tests that leave the cluster as it was."""
    _require_namespaces()
    with TestNetwork() as net:
        cluster = RayCluster(net)
        try:
            cluster.start()
            cluster.add_node("w1")
            alive = cluster.wait_for_nodes(2)
            assert alive == sorted([cluster.head.address, cluster.nodes["w1"].address])
            yield cluster
        finally:
            cluster.close()
