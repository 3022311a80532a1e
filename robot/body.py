"""Development: a genome grows into a body of modules placed on a 3-D grid.

Each module fills one cell of the grid, so two modules in one cell cannot both exist: as in
the paper's builder, the one met first is built and the other is skipped with its subtree,
but stays in the genome (it counts for the size rule, diversity and mutation). Placement
uses integer rotation matrices so cells are exact; the worker turns the same frames into
metres. The ``sides`` subtree is built on the core's left,
then mirrored onto its right by swapping left and right all the way down and mapping each
rotation r to -r, which is exactly the reflection of the left copy in the x-z plane (a test
proves it).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
from typing import Literal, TypeAlias

import numpy as np
import numpy.typing as npt

from robofarm.robot.genome import (
    Brick,
    Core,
    Genome,
    Hinge,
    Module,
    Node,
    Path,
    children,
    hinges,
    path_text,
)
from robofarm.robot.size import MAX_BUILT_MODULES, genome_size

IntMatrix = npt.NDArray[np.int64]
Cell: TypeAlias = tuple[int, int, int]
UnbuiltReason: TypeAlias = Literal["cell taken", "size cap", "parent not built"]


def _rz(deg: int) -> IntMatrix:
    c, s = {0: (1, 0), 90: (0, 1), 180: (-1, 0), 270: (0, -1)}[deg % 360]
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=np.int64)


def _ry(deg: int) -> IntMatrix:
    c, s = {0: (1, 0), 90: (0, 1), 180: (-1, 0), 270: (0, -1)}[deg % 360]
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=np.int64)


def rx(deg: int) -> IntMatrix:
    """Rotation of a module about its attachment axis (its local x)."""
    c, s = {0: (1, 0), 90: (0, 1), 180: (-1, 0), 270: (0, -1)}[deg % 360]
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=np.int64)


# Frame of a child attached at a slot, in the parent's frame (x points away from the parent).
SLOT_FRAMES: dict[str, IntMatrix] = {
    "front": _rz(0),
    "back": _rz(180),
    "left": _rz(90),
    "right": _rz(270),
    "up": _ry(270),
    "down": _ry(90),
}


@dataclass(frozen=True, slots=True)
class PlacedModule:
    """One built module: where it sits, how it is turned, and what it came from.

    ``slot`` is the physical face of the parent it hangs on (the core's ``sides`` becomes
    ``left`` and, for the mirror copy, ``right``). ``hinge_index`` points into the genome's
    parameter pairs, shared by a hinge and its mirror image.
    """

    index: int
    kind: str
    parent: int | None
    slot: str | None
    rotation: int
    cell: Cell
    orientation: tuple[int, ...]
    hinge_index: int | None
    mirrored: bool
    path: str

    def matrix(self) -> IntMatrix:
        return np.array(self.orientation, dtype=np.int64).reshape(3, 3)


@dataclass(frozen=True, slots=True, kw_only=True)
class UnbuiltModule:
    """A genome module the builder skipped: it stays in the genome but not in the body.

    ``reason`` is ``"cell taken"`` (another module already fills ``cell``, named by
    ``taken_by``), ``"size cap"`` (the body already had its maximum of modules) or
    ``"parent not built"`` (an ancestor was skipped, so the builder never reached it;
    ``cell`` is then None).
    """

    path: str
    kind: str
    reason: UnbuiltReason
    cell: Cell | None = None
    taken_by: str | None = None


@dataclass(frozen=True, slots=True)
class Body:
    """The developed robot: the built modules in pre-order (a parent precedes its children).

    ``unbuilt`` lists the genome's modules (each mirror copy apart) that were not built, in
    the order the builder met them; ``size + len(unbuilt)`` is the genome's size.
    """

    modules: tuple[PlacedModule, ...]
    mirror_phase: str
    unbuilt: tuple[UnbuiltModule, ...] = ()

    @property
    def size(self) -> int:
        return len(self.modules)

    @property
    def hinge_count(self) -> int:
        return sum(1 for m in self.modules if m.kind == "hinge")

    @property
    def parameter_pairs(self) -> int:
        """Distinct (amplitude, phase) pairs of built hinges: a hinge and its mirror image
        share one, and an unbuilt hinge's pair drives nothing."""
        indices = {m.hinge_index for m in self.modules if m.hinge_index is not None}
        return len(indices)


def mirror_module(node: Module) -> Module:
    """The mirror image of a subtree: left and right swapped, rotations negated."""
    rotation = (360 - node.rotation) % 360
    if isinstance(node, Hinge):
        front = mirror_module(node.front) if node.front is not None else None
        return replace(node, rotation=rotation, front=front)

    def m(child: Module | None) -> Module | None:
        return mirror_module(child) if child is not None else None

    return Brick(
        rotation=rotation,
        front=m(node.front),
        left=m(node.right),
        right=m(node.left),
        up=m(node.up),
        down=m(node.down),
    )


def body_size(genome: Genome) -> int:
    """The genome's size as the paper's size rule counts it (:func:`robot.size.genome_size`).

    The old name stays for its callers; it is the size of the body only when every module
    is built. What was built is :attr:`Body.size`.
    """
    return genome_size(genome)


@dataclass(frozen=True, slots=True)
class _Site:
    """A module the builder has placed, with what its children are placed from."""

    node: Node
    path: Path
    mirrored: bool
    frame: IntMatrix
    cell: Cell
    label: str
    parent: int | None
    slot: str | None
    rotation: int


# The core's children in the order the paper's builder meets them: its genotype's insertion
# order as the reference mapping writes it (left, right, front-back = robofarm back, front,
# sides), the mirrored pair's first copy on the left, then the mirror copy on the right
# (body_genotype_direct.py:45-61). Each entry: genome slot, physical face, mirror copy.
_CORE_BUILD_ORDER: tuple[tuple[str, str, bool], ...] = (
    ("back", "back", False),
    ("front", "front", False),
    ("sides", "left", False),
    ("sides", "right", True),
)
# The order in which Body.modules lists a module's children, by physical face: the order of
# the depth-first builder robofarm had before, so that a body without collisions lists its
# modules (and the worker numbers its MuJoCo bodies) exactly as before.
_CORE_LIST_ORDER: tuple[str, ...] = ("front", "back", "left", "right")
_MIRROR_SLOT = {"left": "right", "right": "left"}


def _build_slots(site: _Site) -> tuple[tuple[str, str, bool], ...]:
    """A placed module's children in build order: genome slot, physical face, mirror copy.

    A brick's children come in genome slot order even in a mirror copy, where each lands on
    the mirrored face: the paper's builder walks the genotype's own children and only turns
    the direction it attaches them to (body_genotype_direct.py:45-51).
    """
    if isinstance(site.node, Core):
        return _CORE_BUILD_ORDER
    return tuple(
        (slot, _MIRROR_SLOT.get(slot, slot) if site.mirrored else slot, site.mirrored)
        for slot in site.node.slots
    )


def develop(genome: Genome, *, max_modules: int = MAX_BUILT_MODULES) -> Body:
    """Place the genome's modules on the grid as the paper's builder does; never refuse one.

    Breadth first from the core, children in the paper's order: a module whose cell is
    already taken, or that arrives once ``max_modules`` modules (core included) are built,
    is skipped together with its whole subtree, whose modules the builder never reaches
    (``body_genotype_direct.py:42-61``). Skipped modules stay in the genome and are listed in
    :attr:`Body.unbuilt`; so which of two modules competing for one cell is built depends on
    this order, the paper's.
    """
    if max_modules < 1:
        raise ValueError(f"max_modules: must be at least 1, got {max_modules}")
    hinge_ids: dict[Path, int] = {path: i for i, (path, _) in enumerate(hinges(genome))}
    identity = np.eye(3, dtype=np.int64)
    sites: list[_Site] = [
        _Site(
            node=genome.core,
            path=(),
            mirrored=False,
            frame=identity,
            cell=(0, 0, 0),
            label="core",
            parent=None,
            slot=None,
            rotation=0,
        )
    ]
    built_children: dict[int, dict[str, int]] = {0: {}}
    occupied: dict[Cell, str] = {(0, 0, 0): "core"}
    unbuilt: list[UnbuiltModule] = []
    queue: deque[int] = deque([0])
    while queue:
        site_id = queue.popleft()
        site = sites[site_id]
        for genome_slot, face, mirrored in _build_slots(site):
            child: Module | None = getattr(site.node, genome_slot)
            if child is None:
                continue
            path = (*site.path, genome_slot)
            label = _label(path, mirrored)
            slot_frame = site.frame @ SLOT_FRAMES[face]
            step = slot_frame[:, 0]
            cell = (
                site.cell[0] + int(step[0]),
                site.cell[1] + int(step[1]),
                site.cell[2] + int(step[2]),
            )
            if cell in occupied:
                unbuilt.append(
                    UnbuiltModule(
                        path=label,
                        kind=child.kind,
                        reason="cell taken",
                        cell=cell,
                        taken_by=occupied[cell],
                    )
                )
                unbuilt.extend(_descendants(child, path, mirrored))
                continue
            if len(occupied) >= max_modules:
                unbuilt.append(
                    UnbuiltModule(path=label, kind=child.kind, reason="size cap", cell=cell)
                )
                unbuilt.extend(_descendants(child, path, mirrored))
                continue
            rotation = (360 - child.rotation) % 360 if mirrored else child.rotation
            occupied[cell] = label
            child_id = len(sites)
            sites.append(
                _Site(
                    node=child,
                    path=path,
                    mirrored=mirrored,
                    frame=slot_frame @ rx(rotation),
                    cell=cell,
                    label=label,
                    parent=site_id,
                    slot=face,
                    rotation=rotation,
                )
            )
            built_children[site_id][face] = child_id
            built_children[child_id] = {}
            queue.append(child_id)

    modules: list[PlacedModule] = []
    index_of: dict[int, int] = {}
    stack = [0]
    while stack:
        site_id = stack.pop()
        site = sites[site_id]
        index_of[site_id] = len(modules)
        modules.append(
            PlacedModule(
                index=len(modules),
                kind=site.node.kind,
                parent=None if site.parent is None else index_of[site.parent],
                slot=site.slot,
                rotation=site.rotation,
                cell=site.cell,
                orientation=tuple(site.frame.ravel().tolist()),
                hinge_index=hinge_ids[site.path] if isinstance(site.node, Hinge) else None,
                mirrored=site.mirrored,
                path=site.label,
            )
        )
        faces = _CORE_LIST_ORDER if isinstance(site.node, Core) else site.node.slots
        kids = built_children[site_id]
        stack.extend(kids[face] for face in reversed(faces) if face in kids)
    return Body(modules=tuple(modules), mirror_phase=genome.mirror_phase, unbuilt=tuple(unbuilt))


def _label(path: Path, mirrored: bool) -> str:
    """The path users see: a mirror copy still names the genome node it was built from."""
    return path_text(path) + (" (mirror copy)" if mirrored else "")


def _descendants(node: Module, path: Path, mirrored: bool) -> list[UnbuiltModule]:
    """The subtree below a skipped module, in pre-order: the builder never reaches it."""
    out: list[UnbuiltModule] = []
    for slot, child in children(node):
        child_path = (*path, slot)
        label = _label(child_path, mirrored)
        out.append(UnbuiltModule(path=label, kind=child.kind, reason="parent not built"))
        out.extend(_descendants(child, child_path, mirrored))
    return out


def describe_unbuilt(unbuilt: tuple[UnbuiltModule, ...]) -> str:
    """One line for people: the skipped modules with their reason, and how many modules
    below them were skipped with them ("" when everything was built)."""
    if not unbuilt:
        return ""
    roots = [u for u in unbuilt if u.reason != "parent not built"]
    parts = [
        f"{u.path} (cell taken by {u.taken_by})" if u.taken_by else f"{u.path} ({u.reason})"
        for u in roots
    ]
    below = len(unbuilt) - len(roots)
    noun = "module" if len(unbuilt) == 1 else "modules"
    text = f"{len(unbuilt)} genome {noun} not built: " + ", ".join(parts)
    return text + (f", and {below} below them" if below else "")
