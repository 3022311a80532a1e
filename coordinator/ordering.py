"""The order a generation's robots go to the farm: the longest predicted first.

A generation ends with its slowest task. Dispatched in breeding order, a long task that
happens to come last starts when every other CPU is nearly done and runs alone; sent
first, it runs while the short ones fill the other CPUs around it (longest-processing-time
first list scheduling). Only the order of dispatch changes: every robot's seeds come from
(run seed, generation, index), so the results are the same in any order.

A task's time is predicted from its parent's measured wall time, scaled by how the body
changed (a task's time grows with the simulated modules): on random parents and their
mutants, that prediction ranks the children's times at Spearman 0.76, the child's size
alone at 0.58. Robots without a measured parent (generation 0, a parent that failed) get
their size in the seconds a built module costs in the others.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, TypeAlias

from robofarm import robot

DispatchOrder: TypeAlias = Literal["longest-first", "as-bred"]
DISPATCH_ORDERS: tuple[DispatchOrder, ...] = ("longest-first", "as-bred")


@dataclass(frozen=True, slots=True, kw_only=True)
class Parent:
    """What the prediction needs of a robot's parent: its body size and measured time."""

    size: int
    wall_seconds: float | None


def built_size(genome: robot.Genome) -> int:
    """Modules that are simulated (unbuilt ones cost nothing), at least 1 (the core)."""
    return max(1, robot.develop(genome).size)


def predicted_seconds(sizes: Sequence[int], parents: Sequence[Parent | None]) -> list[float]:
    """Each robot's predicted task time, from its ``sizes`` and its parent (or None).

    The unit is seconds where any parent was measured; with none (generation 0) it is
    the size itself, which orders the robots the same way.
    """
    if len(sizes) != len(parents):
        raise ValueError(f"parents: expected {len(sizes)}, got {len(parents)}")
    rates = [
        p.wall_seconds / p.size
        for p in parents
        if p is not None and p.wall_seconds is not None and p.wall_seconds > 0
    ]
    per_module = statistics.median(rates) if rates else 1.0
    out = []
    for size, parent in zip(sizes, parents, strict=True):
        if parent is not None and parent.wall_seconds is not None and parent.wall_seconds > 0:
            out.append(parent.wall_seconds * size / parent.size)
        else:
            out.append(per_module * size)
    return out


def dispatch_order(predicted: Sequence[float], order: DispatchOrder) -> list[int]:
    """Indices into ``predicted`` in the order to dispatch; ties keep breeding order."""
    indices = list(range(len(predicted)))
    if order == "as-bred":
        return indices
    if order != "longest-first":
        raise ValueError(f"dispatch_order: expected one of {DISPATCH_ORDERS}, got {order!r}")
    return sorted(indices, key=lambda i: -predicted[i])
