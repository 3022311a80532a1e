"""Which nodes may evaluate a run, and the one line said when none may."""

from __future__ import annotations

from typing import Any

from robofarm.coordinator.physics import PhysicsGate, no_match, node_resources, task_resources
from robofarm.worker.stack import current

HERE = current(native_filter=False)


def _gate() -> PhysicsGate:
    return PhysicsGate(fingerprint=HERE.fingerprint, parts=HERE.physics_parts(), note=print)


def _node(address: str, labels: dict[str, str], resources: dict[str, float]) -> dict[str, Any]:
    return {"Alive": True, "NodeManagerAddress": address, "Labels": labels, "Resources": resources}


def test_a_live_node_with_the_runs_resource_matches() -> None:
    nodes = [_node("10.0.0.1", HERE.labels(), {"CPU": 2.0, **node_resources(HERE.fingerprint)})]
    assert no_match(_gate(), nodes) is None
    (share,) = task_resources(HERE.fingerprint).values()
    (amount,) = node_resources(HERE.fingerprint).values()
    assert 0 < share * 10_000 <= amount  # far more task slots than any node has CPUs


def test_without_one_the_line_names_each_node_and_what_differs() -> None:
    other = {**HERE.labels(), "robofarm-mujoco": "4.0.0", "robofarm-physics": "ffff"}
    dead = {**_node("10.0.0.9", HERE.labels(), node_resources(HERE.fingerprint)), "Alive": False}
    nodes = [_node("10.0.0.2", other, {"CPU": 1.0, "robofarm-physics-ffff": 1000.0}), dead]
    nodes.append(_node("10.0.0.3", {}, {"CPU": 4.0}))
    line = no_match(_gate(), nodes)
    assert line is not None and "\n" not in line
    assert HERE.fingerprint in line
    assert "10.0.0.2: mujoco 4.0.1 -> 4.0.0" in line
    assert "10.0.0.3: no robofarm physics" in line
    assert "10.0.0.9" not in line  # a dead node's resource is no match


def test_an_empty_farm_says_so() -> None:
    line = no_match(_gate(), [])
    assert line is not None and "no live node" in line
