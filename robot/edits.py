"""The paper's two body edits on a genome tree: insert a module at a slot, remove a module.

They decide nothing at random (the operators draw where to edit), so their rules, which
are the paper's ``add_random_module_to_block`` and ``remove_node``
(``body_genotype_direct.py:119-139, 201-223``), can be tested on hand-made trees. Neither
looks at grid cells: a genome may hold modules that the builder will not build.
"""

from __future__ import annotations

from dataclasses import replace

from robofarm.robot.genome import (
    Brick,
    Core,
    Genome,
    Hinge,
    Module,
    Path,
    children,
    get_node,
    set_node,
)

# Where the removed module's children go when its parent is the core, by the child's slot.
# The paper keeps a child's own slot name, so a child lands on the core's slot of that name
# in the paper's naming (its core's left / right are robofarm's back / front), and a brick's
# front child goes to the core's front-back pair, robofarm's sides
# (body_genotype_direct.py:208-217); up and down have no core slot of that name.
_CORE_SLOT_FOR: dict[str, str] = {"front": "sides", "left": "back", "right": "front"}


def insert_module(genome: Genome, path: Path, slot: str, new: Module) -> Genome:
    """``new`` hung on ``slot`` of the node at ``path``; a subtree already there moves under it.

    The displaced subtree goes on the new module's front (a hinge's only slot, a brick's
    front), as the paper's add mutation does; whatever ``new`` held there is replaced.
    """
    node = get_node(genome, path)
    if node is None:
        raise ValueError(f"path: no module at {'.'.join(('core', *path))}")
    if slot not in node.slots:
        raise ValueError(f"slot: a {node.kind} has no slot {slot!r} (its slots: {node.slots})")
    displaced: Module | None = getattr(node, slot)
    return set_node(genome, (*path, slot), replace(new, front=displaced))


def remove_module(genome: Genome, path: Path) -> Genome:
    """The genome without the module at ``path``, its children re-attached as the paper does.

    Each child of the removed module moves to a free slot of the removed module's parent
    when the paper's rule finds one, and is dropped with its subtree otherwise:

    - a hinge's child takes the hinge's place;
    - under a hinge, a brick's front child takes the brick's place, its other children go;
    - under a brick, each child goes to the parent's slot of the same name if it is free
      (the removed brick's own slot is free now);
    - under the core, a brick's front child goes to ``sides`` (built twice from then on),
      its left child to ``back`` and its right child to ``front``, each if free; up and
      down go.
    """
    if not path:
        raise ValueError("path: the core cannot be removed")
    parent_path, removed_slot = path[:-1], path[-1]
    parent = get_node(genome, parent_path)
    removed = get_node(genome, path)
    if parent is None or removed is None or isinstance(removed, Core):
        raise ValueError(f"path: no module at {'.'.join(('core', *path))}")
    out = set_node(genome, path, None)
    for child_slot, child in children(removed):
        target = _target_slot(parent, removed, removed_slot, child_slot)
        if target is None:
            continue
        now = get_node(out, parent_path)
        if now is not None and getattr(now, target) is None:
            out = set_node(out, (*parent_path, target), child)
    return out


def _target_slot(
    parent: Core | Brick | Hinge, removed: Module, removed_slot: str, child_slot: str
) -> str | None:
    """The parent's slot a child of the removed module moves to, or None (dropped)."""
    if isinstance(removed, Hinge):
        return removed_slot
    if isinstance(parent, Hinge):
        return "front" if child_slot == "front" else None
    if isinstance(parent, Core):
        return _CORE_SLOT_FOR.get(child_slot)
    return child_slot
