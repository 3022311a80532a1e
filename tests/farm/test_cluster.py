"""A real Ray cluster across network interfaces: head and workers in network namespaces.

The head and each worker are test hosts of their own (``tests/farm/netns.py``): Ray's
traffic between them, and from a driver on one host to the other, crosses veth links
through a bridge. Every cluster runs with Ray's token authentication; a client without
the token is refused, by the client's own check or by the cluster.
"""

from __future__ import annotations

import json
import subprocess
from typing import Any

import pytest

from tests.farm.netns import NetnsError, RayCluster, TestNetwork, list_netns

pytestmark = [pytest.mark.ray, pytest.mark.slow]

PLACE = """
import json, socket, sys
import ray
from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

ray.init(address=sys.argv[1], log_to_driver=False, configure_logging=False)
nodes = {n["NodeManagerAddress"]: n["NodeID"] for n in ray.nodes() if n["Alive"]}

@ray.remote(num_cpus=1)
def where():
    context = ray.get_runtime_context()
    return {"node_id": context.get_node_id(), "ip": ray.util.get_node_ip_address(),
            "hostname": socket.gethostname(), "payload": "x" * 200_000}

placed = {}
for ip, node_id in nodes.items():
    strategy = NodeAffinitySchedulingStrategy(node_id, soft=False)
    placed[ip] = ray.get(where.options(scheduling_strategy=strategy).remote())
    placed[ip]["payload"] = len(placed[ip]["payload"])
print(json.dumps({"nodes": nodes, "placed": placed,
                  "driver_node": ray.get_runtime_context().get_node_id()}))
"""

CONNECT = """
import json, sys
import ray
try:
    ray.init(address=sys.argv[1], log_to_driver=False, configure_logging=False)
except Exception as error:
    print(json.dumps({"connected": False, "error": type(error).__name__, "text": str(error)}))
else:
    print(json.dumps({"connected": True, "cpus": ray.cluster_resources().get("CPU")}))
"""


def test_namespaces_are_linked_and_torn_down() -> None:
    with TestNetwork() as net:
        a, b = net.add_host("a"), net.add_host("b")
        assert net.ping(a, b) and net.ping(b, a)
        out = subprocess.run(a.command(["hostname"]), capture_output=True, text=True, check=True)
        assert out.stdout.strip() == a.netns
        b.link_down()
        assert not net.ping(a, b, attempts=1)
        names = [net.bridge_netns, a.netns, b.netns]
        assert set(names) <= set(list_netns())
    assert not set(names) & set(list_netns())


def test_a_task_placed_on_the_worker_runs_there_across_the_veth(two_nodes: RayCluster) -> None:
    head, worker = two_nodes.head, two_nodes.nodes["w1"]
    before = worker.host.iface_bytes()
    out = two_nodes.driver(PLACE, two_nodes.address)
    assert out.returncode == 0, out.stderr[-3000:]
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert set(report["nodes"]) == {head.address, worker.address}
    assert report["driver_node"] == report["nodes"][head.address]
    on_worker = report["placed"][worker.address]
    assert on_worker["node_id"] == report["nodes"][worker.address]
    assert on_worker["ip"] == worker.address
    assert on_worker["hostname"] == worker.host.netns
    assert report["placed"][head.address]["hostname"] == head.host.netns
    received, sent = (
        now - then for now, then in zip(worker.host.iface_bytes(), before, strict=True)
    )
    assert sent > 200_000 and received > 0  # the worker's result went out through its veth


@pytest.mark.parametrize(
    ("client", "env"),
    [
        ("no token", {"RAY_AUTH_TOKEN_PATH": None}),
        ("wrong token", {"RAY_AUTH_TOKEN_PATH": None, "RAY_AUTH_TOKEN": "0" * 64}),
        ("auth disabled, sends none", {"RAY_AUTH_TOKEN_PATH": None, "RAY_AUTH_MODE": "disabled"}),
    ],
)
@pytest.mark.parametrize("on", ["head", "w1"])
def test_a_client_without_the_token_is_refused(
    two_nodes: RayCluster, client: str, env: dict[str, str | None], on: str
) -> None:
    out = two_nodes.driver(CONNECT, two_nodes.address, env=env, host=on)
    assert out.returncode == 0, out.stderr[-3000:]
    refused = json.loads(out.stdout.strip().splitlines()[-1])
    assert refused["connected"] is False, f"{client} got in"
    assert refused["error"] == "AuthenticationError", refused
    if client != "no token":  # refused by the cluster, not by the client's own check
        assert "InvalidAuthToken" in refused["text"], refused

    out = two_nodes.driver(CONNECT, two_nodes.address, host=on)
    assert out.returncode == 0, out.stderr[-3000:]
    assert json.loads(out.stdout.strip().splitlines()[-1]) == {"connected": True, "cpus": 2.0}


def test_a_node_with_a_wrong_token_cannot_join(make_cluster: Any) -> None:
    cluster: RayCluster = make_cluster(workers=0)
    wrong = {"RAY_AUTH_TOKEN_PATH": None, "RAY_AUTH_TOKEN": "1" * 64}
    with pytest.raises(NetnsError, match=r"(?s)ray start on w1 failed.*InvalidAuthToken"):
        cluster.add_node("w1", env=wrong)
    assert cluster.wait_for_nodes(1, timeout=2) == [cluster.head.address]
