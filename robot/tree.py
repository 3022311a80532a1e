"""The genome as a labelled ordered tree, the input of tree edit distance.

Diversity is measured on genome trees (not developed bodies): node label = module type,
children in canonical slot order, empty slots left out. Plain tuples keep it hashable so
identical trees in a population are found by a dict lookup.
"""

from __future__ import annotations

from typing import TypeAlias

from robofarm.robot.genome import Genome, Node, children

LabelledTree: TypeAlias = tuple[str, tuple["LabelledTree", ...]]


def labelled_tree(genome: Genome) -> LabelledTree:
    return _tree(genome.core)


def _tree(node: Node) -> LabelledTree:
    return (node.kind, tuple(_tree(child) for _, child in children(node)))
