"""Development: a genome grows into a body of modules placed on a 3-D grid.

The grid is what makes a body buildable: each module fills one cell, so two modules in one
cell cannot both exist. Placement uses integer rotation matrices so cells are exact; the
worker turns the same frames into metres. The ``sides`` subtree is built on the core's left,
then mirrored onto its right by swapping left and right all the way down and mapping each
rotation r to -r, which is exactly the reflection of the left copy in the x-z plane (a test
proves it).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from robot.errors import GenomeError
from robot.genome import Brick, Genome, Hinge, Module, Path, children, hinges, path_text

DEFAULT_MAX_SIZE = 20

IntMatrix = npt.NDArray[np.int64]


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
    cell: tuple[int, int, int]
    orientation: tuple[int, ...]
    hinge_index: int | None
    mirrored: bool
    path: str

    def matrix(self) -> IntMatrix:
        return np.array(self.orientation, dtype=np.int64).reshape(3, 3)


@dataclass(frozen=True, slots=True)
class Body:
    """The developed robot, modules in pre-order (a parent precedes its children)."""

    modules: tuple[PlacedModule, ...]
    mirror_phase: str

    @property
    def size(self) -> int:
        return len(self.modules)

    @property
    def hinge_count(self) -> int:
        return sum(1 for m in self.modules if m.kind == "hinge")

    @property
    def parameter_pairs(self) -> int:
        """Distinct (amplitude, phase) pairs: the learner's dimension is twice this."""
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


def _subtree_size(node: Module | None) -> int:
    if node is None:
        return 0
    return 1 + sum(_subtree_size(child) for _, child in children(node))


def body_size(genome: Genome) -> int:
    """Modules of the developed body, computed without placing them (the core counts)."""
    core = genome.core
    return 1 + _subtree_size(core.front) + _subtree_size(core.back) + 2 * _subtree_size(core.sides)


def develop(genome: Genome, *, max_size: int = DEFAULT_MAX_SIZE) -> Body:
    """Place every module; refuse a body over ``max_size`` or with two modules in a cell."""
    if max_size < 1:
        raise ValueError(f"max_size: must be at least 1, got {max_size}")
    size = body_size(genome)
    if size > max_size:
        raise GenomeError("core", f"body has {size} modules, over the size cap of {max_size}")

    hinge_ids: dict[Path, int] = {path: i for i, (path, _) in enumerate(hinges(genome))}
    modules: list[PlacedModule] = [
        PlacedModule(
            index=0,
            kind="core",
            parent=None,
            slot=None,
            rotation=0,
            cell=(0, 0, 0),
            orientation=tuple(np.eye(3, dtype=np.int64).ravel().tolist()),
            hinge_index=None,
            mirrored=False,
            path="core",
        )
    ]
    occupied: dict[tuple[int, int, int], str] = {(0, 0, 0): "core"}
    identity = np.eye(3, dtype=np.int64)

    def place(
        node: Module,
        genome_path: Path,
        parent: int,
        parent_frame: IntMatrix,
        parent_cell: tuple[int, int, int],
        slot: str,
        mirrored: bool,
    ) -> None:
        slot_frame = parent_frame @ SLOT_FRAMES[slot]
        step = slot_frame[:, 0]
        cell = (
            parent_cell[0] + int(step[0]),
            parent_cell[1] + int(step[1]),
            parent_cell[2] + int(step[2]),
        )
        label = path_text(genome_path) + (" (mirror copy)" if mirrored else "")
        if cell in occupied:
            raise GenomeError(
                label, f"module would fill cell {cell}, already taken by {occupied[cell]}"
            )
        occupied[cell] = label
        frame = slot_frame @ rx(node.rotation)
        hinge_index = None
        if isinstance(node, Hinge):
            hinge_index = hinge_ids[genome_path]
        index = len(modules)
        modules.append(
            PlacedModule(
                index=index,
                kind=node.kind,
                parent=parent,
                slot=slot,
                rotation=node.rotation,
                cell=cell,
                orientation=tuple(frame.ravel().tolist()),
                hinge_index=hinge_index,
                mirrored=mirrored,
                path=label,
            )
        )
        for child_slot, child in children(node):
            # A mirrored copy's paths still name the genome node it was built from.
            source_slot = _MIRROR_SLOT.get(child_slot, child_slot) if mirrored else child_slot
            place(child, (*genome_path, source_slot), index, frame, cell, child_slot, mirrored)

    core = genome.core
    if core.front is not None:
        place(core.front, ("front",), 0, identity, (0, 0, 0), "front", False)
    if core.back is not None:
        place(core.back, ("back",), 0, identity, (0, 0, 0), "back", False)
    if core.sides is not None:
        place(core.sides, ("sides",), 0, identity, (0, 0, 0), "left", False)
        place(mirror_module(core.sides), ("sides",), 0, identity, (0, 0, 0), "right", True)
    return Body(modules=tuple(modules), mirror_phase=genome.mirror_phase)


_MIRROR_SLOT = {"left": "right", "right": "left"}
