"""The genome: an immutable tree of core, brick and hinge nodes, children keyed by slot.

Nodes are frozen dataclasses so a genome can be shared between a parent, its offspring and
the database layer without anyone mutating what another holds; operators build new trees.
Slot order below is the canonical order used everywhere a tree is walked (parameter vectors,
JSON, tree edit distance), so changing it changes every stored result.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field, fields, replace
from typing import Any, Literal, TypeAlias, TypeVar

ROTATIONS: tuple[int, ...] = (0, 90, 180, 270)
CORE_SLOTS: tuple[str, ...] = ("front", "back", "sides")
BRICK_SLOTS: tuple[str, ...] = ("front", "left", "right", "up", "down")
HINGE_SLOTS: tuple[str, ...] = ("front",)
MirrorPhase: TypeAlias = Literal["same", "opposite"]
MIRROR_PHASES: tuple[str, ...] = ("same", "opposite")


@dataclass(frozen=True, slots=True)
class Brick:
    """A passive cube with five child faces."""

    rotation: int = 0
    front: Module | None = None
    left: Module | None = None
    right: Module | None = None
    up: Module | None = None
    down: Module | None = None

    kind: Literal["brick"] = field(default="brick", init=False, repr=False)
    slots = BRICK_SLOTS


@dataclass(frozen=True, slots=True)
class Hinge:
    """An actuated joint; ``amplitude`` and ``phase`` are its sine controller in [0, 1]."""

    rotation: int = 0
    amplitude: float = 0.5
    phase: float = 0.5
    front: Module | None = None

    kind: Literal["hinge"] = field(default="hinge", init=False, repr=False)
    slots = HINGE_SLOTS


Module: TypeAlias = Brick | Hinge


@dataclass(frozen=True, slots=True)
class Core:
    """The robot's head. ``sides`` is built on the left and mirrored on the right."""

    front: Module | None = None
    back: Module | None = None
    sides: Module | None = None

    kind: Literal["core"] = field(default="core", init=False, repr=False)
    slots = CORE_SLOTS


Node: TypeAlias = Core | Brick | Hinge
N = TypeVar("N", Core, Brick, Hinge)
Path: TypeAlias = tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Genome:
    """A whole robot: the tree and the phase relation of mirrored hinges."""

    core: Core = field(default_factory=Core)
    mirror_phase: MirrorPhase = "same"


def children(node: Node) -> Iterator[tuple[str, Module]]:
    """The occupied slots of ``node`` in canonical slot order."""
    for slot in node.slots:
        child = getattr(node, slot)
        if child is not None:
            yield slot, child


def walk(genome: Genome) -> Iterator[tuple[Path, Node]]:
    """Every node of the genome tree in pre-order, with its path of slot names."""
    stack: list[tuple[Path, Node]] = [((), genome.core)]
    while stack:
        path, node = stack.pop()
        yield path, node
        stack.extend(((*path, slot), child) for slot, child in reversed(list(children(node))))


def path_text(path: Path) -> str:
    """The dotted form users see in messages, ``core.sides.front``."""
    return ".".join(("core", *path))


def get_node(genome: Genome, path: Path) -> Node | None:
    node: Node | None = genome.core
    for slot in path:
        if node is None:
            return None
        node = getattr(node, slot)
    return node


def set_node(genome: Genome, path: Path, new: Module | None) -> Genome:
    """A copy of ``genome`` with the subtree at ``path`` (not the core) replaced by ``new``."""
    if not path:
        raise ValueError("path: the core cannot be replaced by a module")

    def rebuild(node: N, rest: Path) -> N:
        slot = rest[0]
        changes: dict[str, Any]
        if len(rest) == 1:
            changes = {slot: new}
        else:
            child = getattr(node, slot)
            if child is None:
                raise ValueError(f"path: {path_text(path[: len(path) - len(rest) + 1])} is empty")
            changes = {slot: rebuild(child, rest[1:])}
        return replace(node, **changes)

    return replace(genome, core=rebuild(genome.core, path))


def hinges(genome: Genome) -> list[tuple[Path, Hinge]]:
    """The genome's hinges in canonical order: one (amplitude, phase) pair each.

    A hinge inside ``sides`` appears once although it is built twice: both copies share
    its pair, which is why the learner's parameter vector is indexed by this list.
    """
    return [(path, node) for path, node in walk(genome) if isinstance(node, Hinge)]


def parameters(genome: Genome) -> tuple[float, ...]:
    """The controller parameters as a flat vector ``(A0, P0, A1, P1, ...)``."""
    out: list[float] = []
    for _, hinge in hinges(genome):
        out.extend((hinge.amplitude, hinge.phase))
    return tuple(out)


def with_parameters(genome: Genome, params: tuple[float, ...] | list[float]) -> Genome:
    """The genome with its hinge parameters replaced, in the order of :func:`parameters`."""
    found = hinges(genome)
    if len(params) != 2 * len(found):
        raise ValueError(
            f"params: expected {2 * len(found)} values (amplitude, phase per hinge), "
            f"got {len(params)}"
        )
    for value in params:
        if not 0.0 <= float(value) <= 1.0:
            raise ValueError(f"params: every value must lie in [0, 1], got {value}")
    out = genome
    for i, (path, hinge) in enumerate(found):
        new = replace(hinge, amplitude=float(params[2 * i]), phase=float(params[2 * i + 1]))
        out = set_node(out, path, new)
    return out


def node_fields(node: Node) -> list[str]:
    """Non-slot data fields of a node, for serialisation."""
    return [f.name for f in fields(node) if f.name not in node.slots and f.name != "kind"]
