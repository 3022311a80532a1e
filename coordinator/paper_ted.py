"""The paper's own tree edit distance, exact and fast enough for every generation.

The paper (de Bruin, Glette, Ellefsen) reports diversity as the mean over all unordered pairs
of a *top-down* tree edit distance (its ``selection.py``), not the Zhang-Shasha distance of
``coordinator.diversity``: the roots are compared (relabel 1 when the module types differ),
and their child lists are aligned as sequences, where deleting or inserting a child costs the
size of its whole subtree and matching two children costs their own distance, recursively.
It never moves a node up or down a level, so it is never below Zhang-Shasha on the same
ordered trees; to compare robofarm's runs with the paper's figures both numbers are stored.

The children are in the order in which the paper's genotypes hold them. For a robofarm
genome that is the reference harness's mapping (``core.front`` -> the paper's ``right``,
``back`` -> ``left``, ``sides`` -> its front/back pair, inserted back, front, sides); bricks
front, left, right, up, down; a hinge its one child. ``sides`` is one genotype subtree, so
the mirrored side counts once. The tree is the genome, modules that cannot be built included.

Speed, exactly: all subtrees of a population are hash-consed (``diversity._Canon``), so a
distance between two subtrees depends only on their two ids and is computed once however
many genome pairs contain it. Only pairs at the same depth of two genomes are ever compared;
they are found level by level with whole-array numpy operations, and then solved in waves of
increasing height (a pair needs only pairs of strictly lower height), each wave's sequence
alignments run side by side along one numpy axis.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robofarm import robot
from robofarm.coordinator.diversity import (
    IntArray,
    LabelledTree,
    _Canon,
    _check_tree,
)

__all__ = [
    "PAPER_SLOT_ORDER",
    "diversity_paper",
    "mean_paper_distance",
    "paper_distance_matrix",
    "paper_tree",
    "paper_tree_edit_distance",
]

PAPER_SLOT_ORDER: dict[str, tuple[str, ...]] = {
    "core": ("back", "front", "sides"),
    "brick": ("front", "left", "right", "up", "down"),
    "hinge": ("front",),
}
"""Child order of each module type: the order the paper's genotype dicts hold them in, which
is the order its distance aligns them in (``core.back`` is the paper's first child)."""

# Pair sub-problems expanded or solved per numpy pass: bounds the (pairs, K, K) work arrays
# (a few tens of MB) without making the Python loop noticeable.
_CHUNK_PAIRS = 1 << 16
# Subtree-pair tables up to this many entries (32 MB of int32: ~2,900 distinct subtrees,
# where 200 random 20-module genomes have ~700) are dense arrays, larger ones sorted codes.
_DENSE_LIMIT = 1 << 23


def paper_tree(genome: robot.Genome) -> LabelledTree:
    """The genome as the paper's genotype tree: module types, children in paper order."""
    out: list[LabelledTree] = []
    stack: list[tuple[robot.Node, bool]] = [(genome.core, False)]
    while stack:  # iterative post-order: a long hinge chain must not hit the recursion limit
        node, expanded = stack.pop()
        slots = (getattr(node, s) for s in PAPER_SLOT_ORDER[node.kind])
        kids = [child for child in slots if child is not None]
        if expanded:
            n = len(kids)
            built = tuple(out[len(out) - n :])
            del out[len(out) - n :]
            out.append((node.kind, built))
        else:
            stack.append((node, True))
            stack.extend((child, False) for child in reversed(kids))
    return out[0]


# ------------------------------------------------------------------------------ engine


@dataclass(frozen=True)
class _Nodes:
    """The interned subtrees as arrays, plus one empty sentinel id ``empty`` (size 0) that
    pads every child list to ``width``: aligning a zero-size child costs nothing either way,
    so padding changes no distance and lets all pairs share one DP shape."""

    empty: int
    width: int
    size: IntArray  # (empty + 1,)
    label: IntArray  # (empty + 1,); -1 for the sentinel
    height: IntArray  # (empty + 1,); 0 for leaves
    kids: IntArray  # (empty + 1, width), padded with ``empty``


def _nodes(canon: _Canon) -> _Nodes:
    count = len(canon.size)
    width = max(1, max((len(k) for k in canon.kids), default=1))
    kids = np.full((count + 1, width), count, dtype=np.int64)
    height = np.zeros(count + 1, dtype=np.int64)
    for c, ks in enumerate(canon.kids):  # post-order ids: children come first
        if ks:
            kids[c, : len(ks)] = ks
            height[c] = 1 + max(int(height[k]) for k in ks)
    size = np.array([*canon.size, 0], dtype=np.int64)
    label = np.array([*canon.label, -1], dtype=np.int64)
    return _Nodes(count, width, size, label, height, kids)


def _chunks(count: int) -> Iterator[slice]:
    for start in range(0, count, _CHUNK_PAIRS):
        yield slice(start, min(start + _CHUNK_PAIRS, count))


def _kid_pairs(nodes: _Nodes, xs: IntArray, ys: IntArray) -> tuple[IntArray, IntArray]:
    """Every (child of x, child of y) of each pair, ordered (lo, hi), shape (P, K, K)."""
    a = nodes.kids[xs][:, :, None]
    b = nodes.kids[ys][:, None, :]
    return np.minimum(a, b), np.maximum(a, b)


class _PairTable:
    """Distances of subtree pairs keyed by ``lo * base + hi`` (``lo <= hi``): one dense array
    while ``base**2`` is small (direct indexing is what makes the waves fast), else a sorted
    code array with binary search, so that a huge population cannot exhaust memory."""

    def __init__(self, base: int) -> None:
        self.base = base
        self.dense = base * base <= _DENSE_LIMIT
        self._seen = np.zeros(base * base if self.dense else 0, dtype=bool)
        self.codes: IntArray = np.zeros(0, dtype=np.int64)
        self._values: npt.NDArray[np.int32] = np.zeros(0, dtype=np.int32)

    def add_new(self, codes: IntArray) -> IntArray:
        """Record ``codes``; return those not recorded before, sorted and unique."""
        if self.dense:
            fresh = np.unique(codes[~self._seen[codes]])
            self._seen[fresh] = True
        else:
            fresh = np.setdiff1d(np.unique(codes), self.codes, assume_unique=True)
            self.codes = np.union1d(self.codes, fresh)
        return fresh

    def freeze(self) -> None:
        """All pairs are known: allocate the value storage."""
        if self.dense:
            self.codes = np.flatnonzero(self._seen)
            self._values = np.zeros(self.base * self.base, dtype=np.int32)
        else:
            self._values = np.zeros(self.codes.size, dtype=np.int32)

    def get(self, codes: IntArray) -> IntArray:
        """Values of recorded ``codes`` (any shape)."""
        at = codes if self.dense else np.searchsorted(self.codes, codes)
        return self._values[at].astype(np.int64)

    def put(self, codes: IntArray, values: IntArray) -> None:
        if self.dense:
            self._values[codes] = values
        else:
            self._values[np.searchsorted(self.codes, codes)] = values


def _reachable_pairs(nodes: _Nodes, codes: IntArray) -> _PairTable:
    """Every non-trivial subtree pair that the distances of pair ``codes`` need: the pairs
    at equal depth below them, found level by level.

    Trivial pairs (equal ids, or one side empty) are answered without the table."""
    base = nodes.empty + 1
    table = _PairTable(base)
    frontier = table.add_new(codes)
    while frontier.size:
        found: list[IntArray] = []
        for part in _chunks(frontier.size):
            lo, hi = _kid_pairs(nodes, frontier[part] // base, frontier[part] % base)
            keep = (lo != hi) & (hi != nodes.empty)
            found.append(lo[keep] * base + hi[keep])
        frontier = table.add_new(np.concatenate(found))
    table.freeze()
    return table


def _solve(nodes: _Nodes, table: _PairTable) -> None:
    """Fill in the distances of every pair in ``table``: each needs only pairs of lower
    height, which the waves solve first."""
    base = nodes.empty + 1
    width = nodes.width
    pairs = table.codes
    xs, ys = pairs // base, pairs % base
    wave = np.minimum(nodes.height[xs], nodes.height[ys])
    order = np.argsort(wave, kind="stable")
    bounds = np.flatnonzero(np.diff(wave[order])) + 1
    for group in np.split(order, bounds):
        for part in _chunks(group.size):
            idx = group[part]
            x, y = xs[idx], ys[idx]
            lo, hi = _kid_pairs(nodes, x, y)
            trivial = (lo == hi) | (hi == nodes.empty)
            # equal subtrees cost 0; against the empty pad, the other's size (0 if both)
            known = np.where(lo == hi, 0, nodes.size[lo])
            code = lo * base + hi
            code[trivial] = pairs[0]
            match = np.where(trivial, known, table.get(code))
            drop = nodes.size[nodes.kids[x]]  # (P, K): delete child i of x
            add = nodes.size[nodes.kids[y]]  # (P, K): insert child j of y
            prev = np.zeros((idx.size, width + 1), dtype=np.int64)
            np.cumsum(add, axis=1, out=prev[:, 1:])
            for i in range(width):
                cur = np.empty_like(prev)
                cur[:, 0] = prev[:, 0] + drop[:, i]
                for j in range(width):
                    best = np.minimum(prev[:, j + 1] + drop[:, i], prev[:, j] + match[:, i, j])
                    np.minimum(best, cur[:, j] + add[:, j], out=cur[:, j + 1])
                prev = cur
            table.put(pairs[idx], (nodes.label[x] != nodes.label[y]) + prev[:, width])


def _root_matrix(canon: _Canon, roots: Sequence[int]) -> IntArray:
    """Distance matrix between the interned trees ``roots`` (distinct or not)."""
    count = len(roots)
    matrix = np.zeros((count, count), dtype=np.int64)
    if count < 2:
        return matrix
    nodes = _nodes(canon)
    base = nodes.empty + 1
    r = np.asarray(roots, dtype=np.int64)
    i, j = np.triu_indices(count, 1)
    lo, hi = np.minimum(r[i], r[j]), np.maximum(r[i], r[j])
    distinct = lo != hi
    codes = lo[distinct] * base + hi[distinct]
    table = _reachable_pairs(nodes, codes)
    if table.codes.size:
        _solve(nodes, table)
    upper = np.zeros(i.size, dtype=np.int64)
    upper[distinct] = table.get(codes)
    matrix[i, j] = upper
    matrix[j, i] = upper
    return matrix


@dataclass(frozen=True)
class _Population:
    canon: _Canon
    roots: list[int]  # interned id of each distinct tree
    counts: IntArray  # multiplicity of each distinct tree
    where: IntArray  # index into ``roots`` of every input tree


def _intern(trees: Sequence[LabelledTree], name: str) -> _Population:
    canon = _Canon()
    slot: dict[int, int] = {}
    roots: list[int] = []
    counts: list[int] = []
    where: list[int] = []
    for n, tree in enumerate(trees):
        _check_tree(tree, f"{name}[{n}]")
        root = canon.add(tree)
        k = slot.setdefault(root, len(roots))
        if k == len(roots):
            roots.append(root)
            counts.append(0)
        counts[k] += 1
        where.append(k)
    return _Population(
        canon, roots, np.array(counts, dtype=np.int64), np.array(where, dtype=np.int64)
    )


# -------------------------------------------------------------------------- public API


def paper_tree_edit_distance(a: LabelledTree, b: LabelledTree) -> int:
    """The paper's top-down distance between two trees (children in the order given)."""
    pop = _intern([a, b], "trees")
    return int(_root_matrix(pop.canon, pop.roots)[pop.where[0], pop.where[1]])


def paper_distance_matrix(trees: Sequence[LabelledTree]) -> IntArray:
    """All pairwise paper distances (``int64``, symmetric, zero diagonal)."""
    pop = _intern(trees, "trees")
    matrix = _root_matrix(pop.canon, pop.roots)
    return matrix[np.ix_(pop.where, pop.where)]


def mean_paper_distance(trees: Sequence[LabelledTree]) -> float:
    """Mean paper distance over all unordered pairs ``i < j`` (0.0 for fewer than two);
    copies are computed once and weighted by their multiplicities."""
    pop = _intern(trees, "trees")
    total = len(trees)
    if len(pop.roots) < 2:
        return 0.0
    matrix = _root_matrix(pop.canon, pop.roots)
    weighted = int(np.triu(matrix * np.outer(pop.counts, pop.counts), 1).sum())
    return weighted / (total * (total - 1) // 2)


def diversity_paper(genomes: Sequence[robot.Genome]) -> float:
    """A population's diversity as the paper's figures report it: the mean pairwise
    top-down distance of the genome trees in the paper's child order."""
    return mean_paper_distance([paper_tree(g) for g in genomes])
