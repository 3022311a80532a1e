"""One physics per run across a farm: which nodes may evaluate a run's robots, and why none.

A node started by ``robofarm node`` (or the embedded cluster) advertises its physics
fingerprint as a Ray custom resource (``worker.stack.resource_name``) and its readable parts
as node labels. A run's tasks ask for a sliver of the run's resource, so Ray's own scheduler
places them on matching nodes only, guesses included; where no node of the farm has it,
Ray would keep them pending without a word, so the dispatcher asks here first and, while
none matches, says why in one line (the coordinator's log and the run's ``waiting`` note,
shown by ``robofarm runs`` and the API) and waits for one to join.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from robofarm.worker.stack import differences, parts_of_labels, resource_name

TASK_SHARE = 0.001
"""How much of its node's physics resource a task asks for: a node advertises
``NODE_AMOUNT``, so this never limits how many run at once (CPUs do)."""
NODE_AMOUNT = 1000.0


@dataclass(frozen=True, slots=True, kw_only=True)
class PhysicsGate:
    """What a run's tasks need of a node, and where to say that no node has it."""

    fingerprint: str
    parts: Mapping[str, str]
    """The run's physics parts (``Stack.physics_parts``), to name what differs."""
    note: Callable[[str | None], None]
    """Told the one-line reason while no node matches, and None once one does."""

    @property
    def resource(self) -> str:
        return resource_name(self.fingerprint)


def node_resources(fingerprint: str) -> dict[str, float]:
    """The custom resource a node with this fingerprint advertises (``ray start --resources``)."""
    return {resource_name(fingerprint): NODE_AMOUNT}


def task_resources(fingerprint: str) -> dict[str, float]:
    return {resource_name(fingerprint): TASK_SHARE}


def no_match(gate: PhysicsGate, nodes: Iterable[Mapping[str, Any]]) -> str | None:
    """None if some live node of ``nodes`` (``ray.nodes()``) has the run's physics; else one
    line naming, for each live node, what differs from the run's."""
    alive = [n for n in nodes if n.get("Alive")]
    if any(gate.resource in (n.get("Resources") or {}) for n in alive):
        return None
    described = []
    for node in alive:
        where = node.get("NodeManagerAddress") or node.get("NodeID", "?")
        parts = parts_of_labels(node.get("Labels") or {})
        if not parts:
            described.append(f"{where}: no robofarm physics (started without `robofarm node`)")
            continue
        changed = differences(gate.parts, parts)
        described.append(f"{where}: {', '.join(changed) or 'same parts, other fingerprint'}")
    farm = "; ".join(described) or "no live node"
    return (
        f"no node of the farm has this run's physics {gate.fingerprint} "
        f"(run -> node: {farm}); start a node installed from requirements.lock"
    )
