"""Population diversity of robot genomes as the mean pairwise tree edit distance.

The evolutionary loop wants a diversity number every generation, and the reference
implementation (``zss``, Zhang-Shasha in pure Python) needs about a minute for a population
of 200 twenty-node genomes.  Approximations or lower bounds would make the number drift
whenever the population's shape distribution changes, so everything here is *exact*: the
result equals ``zss.simple_distance`` with unit costs on every single pair.

The speed comes from three exact observations:

* Zhang-Shasha only ever solves sub-problems of the form "keyroot subtree S against keyroot
  subtree T", and their answers depend only on the *content* of S and T.  Hash-consing all
  subtrees of a population lets every distinct (S, T) pair be solved once, however many
  genomes share it; identical genomes collapse to a multiplicity.
* Those sub-problems only depend on sub-problems of strictly lower keyroot height, so all of
  them in one height "wave" are independent and can be run side by side along one numpy
  axis.
* Inside one sub-problem a row of the forest-distance table depends on its own left
  neighbour only through ``min(left + 1, here)``, which is a running minimum of
  ``value - column``: a handful of whole-array ``np.minimum`` passes per row for *all*
  sub-problems at once (segments are kept apart by per-segment offsets).

Measured on the shared 2-core dev machine: 200 distinct genome-like trees of 15-20 nodes
(19,900 pairs) take ~0.2-0.3 s, against ~70-110 s (load-dependent) for zss on the same pairs.

Mirroring both trees does not change their distance, so the left- or right-path
decomposition is chosen per population, whichever gives less work.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt
import zss

LabelledTree: TypeAlias = tuple[str, tuple["LabelledTree", ...]]
"""``(label, children)``; label is the module type, children are in slot order."""

IntArray: TypeAlias = npt.NDArray[np.int64]

__all__ = [
    "LabelledTree",
    "mean_pairwise_distance",
    "pairwise_distance_matrix",
    "random_tree",
    "to_zss",
    "tree_edit_distance",
]

# The subtree-pair distance table has one 16-bit entry per pair of distinct subtrees; past
# this many distinct subtrees (~70 MB) the population is processed in blocks to bound memory.
_MAX_CANONICAL = 6000
# Columns (all side-by-side sub-problems) per numpy pass: large enough to amortise the
# Python loop, small enough for the working rows to stay in cache.
_CHUNK_COLUMNS = 16384
# Below this many node pairs (measured crossover: ~60-node trees) the numpy set-up costs more
# than a plain Python Zhang-Shasha.
_PYTHON_PAIR_LIMIT = 4000
# Deeper trees stay away from tuple hashing/equality, which recurse in CPython.
_SAFE_DEPTH = 400


# --------------------------------------------------------------------------- validation


def _check_tree(tree: object, name: str) -> int:
    """Fail early with the argument's name, because a bad genome conversion is the likely
    cause and a numpy index error deep in the DP would not say which tree was wrong.

    Returns the depth: Python's own tuple comparison recurses, so very deep trees must
    avoid ``==`` and hashing-based caches."""
    stack: list[tuple[object, str, int]] = [(tree, name, 1)]
    deepest = 0
    while stack:
        node, path, depth = stack.pop()
        if not isinstance(node, tuple) or len(node) != 2:
            raise ValueError(f"{path} must be a (label, children) tuple, got {node!r:.80}")
        label, children = node
        if not isinstance(label, str):
            raise ValueError(f"{path} has a label that is not a str: {label!r:.80}")
        if not isinstance(children, tuple):
            raise ValueError(f"{path} children must be a tuple, got {type(children).__name__}")
        deepest = max(deepest, depth)
        for i, child in enumerate(children):
            stack.append((child, f"{path}[1][{i}]", depth + 1))
    return deepest


def to_zss(tree: LabelledTree) -> zss.Node:
    """Build the reference library's tree, so tests and benchmarks compare like with like."""
    _check_tree(tree, "tree")
    root = zss.Node(tree[0])
    stack: list[tuple[LabelledTree, Any]] = [(tree, root)]
    while stack:
        node, znode = stack.pop()
        for child in node[1]:
            zchild = zss.Node(child[0])
            znode.addkid(zchild)
            stack.append((child, zchild))
    return root


# ------------------------------------------------------------- plain Python Zhang-Shasha


@dataclass(frozen=True)
class _ZsTree:
    """Per-tree Zhang-Shasha arrays, cached because a genome is compared against many."""

    labels: tuple[str, ...]
    lmd: tuple[int, ...]
    # (keyroot, leftmost leaf, columns) where columns are (node, fd column of l(node)-1,
    # node is on the keyroot's leftmost path, label) for nodes l(keyroot)..keyroot.
    keyroots: tuple[tuple[int, int, tuple[tuple[int, int, bool, str], ...]], ...]


@functools.lru_cache(maxsize=4096)
def _zs_prepare(tree: LabelledTree) -> _ZsTree:
    labels: list[str] = []
    lmd: list[int] = []
    keyroot_flags: list[bool] = []
    # Iterative post-order: deep hinge chains must not hit the recursion limit.
    stack: list[tuple[LabelledTree, bool, bool]] = [(tree, False, True)]
    first_leaf: list[int] = []
    while stack:
        node, expanded, is_keyroot = stack.pop()
        if expanded:
            index = len(labels)
            labels.append(node[0])
            n_kids = len(node[1])
            if n_kids:
                # Each child pushed its leftmost leaf; the first child's is the node's.
                lmd.append(first_leaf[-n_kids])
                del first_leaf[-n_kids:]
            else:
                lmd.append(index)
            keyroot_flags.append(is_keyroot)
            first_leaf.append(lmd[-1])
        else:
            stack.append((node, True, is_keyroot))
            for i in range(len(node[1]) - 1, -1, -1):
                stack.append((node[1][i], False, i > 0))
    keyroots = []
    for k, flag in enumerate(keyroot_flags):
        if flag:
            lk = lmd[k]
            cols = tuple((y, lmd[y] - lk, lmd[y] == lk, labels[y]) for y in range(lk, k + 1))
            keyroots.append((k, lk, cols))
    return _ZsTree(tuple(labels), tuple(lmd), tuple(keyroots))


def _zs_distance(a: _ZsTree, b: _ZsTree) -> int:
    """Zhang-Shasha specialised to unit costs; the reference for small single pairs."""
    labels_a, lmd_a = a.labels, a.lmd
    td = [[0] * len(b.labels) for _ in labels_a]
    for i, li, _ in a.keyroots:
        for _, _, cols in b.keyroots:
            width = len(cols) + 1
            rows = [list(range(width))]
            for xa in range(li, i + 1):
                prev = rows[-1]
                x = xa - li + 1
                row = [x] * width
                tdx = td[xa]
                lx = lmd_a[xa]
                left = x
                if lx == li:
                    label_x = labels_a[xa]
                    for y, (yb, q, on_path, label_y) in enumerate(cols, 1):
                        d = prev[y - 1] + (label_x != label_y) if on_path else q + tdx[yb]
                        up = prev[y] + 1
                        if up < d:
                            d = up
                        if left + 1 < d:
                            d = left + 1
                        row[y] = left = d
                        if on_path:
                            tdx[yb] = d
                else:
                    fdp = rows[lx - li]
                    for y, (yb, q, _, _) in enumerate(cols, 1):
                        d = fdp[q] + tdx[yb]
                        up = prev[y] + 1
                        if up < d:
                            d = up
                        if left + 1 < d:
                            d = left + 1
                        row[y] = left = d
                rows.append(row)
    return td[-1][-1]


# ------------------------------------------------------------------ hash-consed subtrees


class _Canon:
    """Hash-consed subtrees, so equal subtrees of different genomes share one id (and so one
    row/column of the distance table).  Ids are assigned in post-order, hence children always
    have smaller ids than their parents, which lets bottom-up passes be plain loops."""

    def __init__(self) -> None:
        self.ids: dict[tuple[int, tuple[int, ...]], int] = {}
        self.label: list[int] = []
        self.kids: list[tuple[int, ...]] = []
        self.size: list[int] = []
        self.codes: dict[str, int] = {}

    def _make(self, label: int, kids: tuple[int, ...]) -> int:
        key = (label, kids)
        found = self.ids.get(key)
        if found is not None:
            return found
        new = len(self.label)
        self.ids[key] = new
        self.label.append(label)
        self.kids.append(kids)
        self.size.append(1 + sum(self.size[k] for k in kids))
        return new

    def add(self, tree: LabelledTree) -> int:
        out: list[int] = []
        stack: list[tuple[LabelledTree, bool]] = [(tree, False)]
        while stack:
            node, expanded = stack.pop()
            if expanded:
                n_kids = len(node[1])
                kids = tuple(out[len(out) - n_kids :])
                del out[len(out) - n_kids :]
                code = self.codes.setdefault(node[0], len(self.codes))
                out.append(self._make(code, kids))
            else:
                stack.append((node, True))
                stack.extend((child, False) for child in reversed(node[1]))
        return out[0]

    def mirrored(self) -> tuple[_Canon, list[int]]:
        """Mirror every subtree, because a right-path decomposition is a left-path one on the
        mirror images and can need far fewer sub-problems for right-heavy genomes."""
        mirror = _Canon()
        mirror.codes = self.codes
        mapping: list[int] = []
        for label, kids in zip(self.label, self.kids, strict=True):
            mapping.append(mirror._make(label, tuple(mapping[k] for k in reversed(kids))))
        return mirror, mapping

    def reachable(self, roots: Sequence[int]) -> set[int]:
        seen: set[int] = set()
        stack = list(roots)
        while stack:
            c = stack.pop()
            if c not in seen:
                seen.add(c)
                stack.extend(self.kids[c])
        return seen

    def keyroots(self, roots: Sequence[int]) -> list[int]:
        """Distinct keyroot subtrees (roots and every non-first child) below ``roots``."""
        result = set(roots)
        for c in self.reachable(roots):
            result.update(self.kids[c][1:])
        return sorted(result)

    def heights(self) -> list[int]:
        """Keyroot nesting height: a sub-problem only needs answers of strictly lower sum of
        heights, which is what makes whole waves of them independent."""
        inner = [-1] * len(self.label)  # highest keyroot strictly inside the subtree
        for c, kids in enumerate(self.kids):
            best = -1
            for i, k in enumerate(kids):
                best = max(best, inner[k], inner[k] + 1 if i else -1)
            inner[c] = best
        return [h + 1 for h in inner]

    def postorder(self, root: int) -> list[int]:
        order: list[int] = []
        stack: list[tuple[int, bool]] = [(root, False)]
        while stack:
            c, expanded = stack.pop()
            if expanded:
                order.append(c)
            else:
                stack.append((c, True))
                stack.extend((k, False) for k in reversed(self.kids[c]))
        return order


# ------------------------------------------------------------------- batched Zhang-Shasha


@dataclass
class _Tables:
    """Flat per-node tables of all keyroot subtrees, indexed by ``offset[k] + position``."""

    offset: IntArray  # start of keyroot subtree k in the flat tables
    size: IntArray  # node count of keyroot subtree k
    height: IntArray  # keyroot height of keyroot subtree k
    node: IntArray  # canonical id of the node
    lmd: IntArray  # 1-based leftmost leaf of the node, local to its keyroot subtree
    label: IntArray  # label code of the node


def _build_tables(canon: _Canon, keyroots: Sequence[int]) -> _Tables:
    heights = canon.heights()
    orders = [canon.postorder(k) for k in keyroots]
    sizes = np.array([len(o) for o in orders], dtype=np.int64)
    offset = np.zeros(len(orders), dtype=np.int64)
    np.cumsum(sizes[:-1], out=offset[1:])
    node = np.fromiter((c for o in orders for c in o), dtype=np.int64, count=int(sizes.sum()))
    owner = np.repeat(np.arange(len(orders)), sizes)
    position = np.arange(node.size) - offset[owner]
    canon_size = np.array(canon.size, dtype=np.int64)
    lmd = position + 2 - canon_size[node]
    label = np.array(canon.label, dtype=np.int64)[node]
    height = np.array([heights[k] for k in keyroots], dtype=np.int64)
    return _Tables(offset, sizes, height, node, lmd, label)


def _run_chunk(
    rows_k: IntArray,
    cols_k: IntArray,
    tab: _Tables,
    td: npt.NDArray[np.signedinteger[Any]],
    stride: int,
) -> None:
    """Solve many keyroot-pair sub-problems side by side, one forest-distance row per step.

    ``rows_k`` must be sorted by decreasing subtree size so that the sub-problems still
    running at step r are a prefix of the column layout.  Writes the subtree-pair distances
    of the two leftmost paths into ``td`` (both orientations)."""
    m = tab.size[rows_k]
    n = tab.size[cols_k]
    groups = len(rows_k)
    width = n + 1  # column 0 of each segment is the empty-forest boundary
    starts = np.zeros(groups + 1, dtype=np.int64)
    np.cumsum(width, out=starts[1:])
    total = int(starts[-1])
    gid = np.repeat(np.arange(groups), width)
    local = np.arange(total) - starts[gid]
    boundary = local == 0
    flat = tab.offset[cols_k][gid] + local - 1
    flat[boundary] = 0
    col_node = tab.node[flat]
    col_node[boundary] = stride - 1  # sentinel column of td: "never take the diagonal"
    col_lmd = tab.lmd[flat]
    col_label = tab.label[flat]
    col_fd = starts[gid] + col_lmd - 1
    col_fd[boundary] = starts[:-1]
    on_path = np.flatnonzero((col_lmd == 1) & ~boundary)
    path_gid = gid[on_path]

    steps = int(m[0])
    r = np.arange(steps)[:, None]
    row_flat = tab.offset[rows_k][None, :] + np.minimum(r, m[None, :] - 1)
    row_node = tab.node[row_flat]
    row_td = row_node * stride
    row_label = tab.label[row_flat]
    row_on_path = (tab.lmd[row_flat] == 1)[:, path_gid]
    row_fd = (tab.lmd[row_flat] - 1) * total
    active = np.searchsorted(-m, -np.arange(1, steps + 1), side="right")

    # Segment separation for the running minimum: every later segment is shifted below
    # every earlier one, so the accumulate restarts at each boundary column.
    spread = int(m.max() + n.max() + 2)
    offset_dtype = np.int32 if spread * (groups + 1) < 2**31 - 1 else np.int64
    shift = (spread * (groups - 1 - gid) - local).astype(offset_dtype)

    # The forest table shares the subtree table's width (see ``_block_distances``); only the
    # shifted running minimum needs the wide type.
    fd_dtype = np.int16 if td.dtype == np.int16 else offset_dtype
    fd = np.empty((steps + 1, total), dtype=fd_dtype)
    fd[0] = local
    fd_flat = fd.reshape(-1)
    wide = np.empty(total, dtype=offset_dtype)
    spare = np.empty(total, dtype=offset_dtype)
    hops = [1 << i for i in range(int(width.max() - 1).bit_length())]
    for step in range(1, steps + 1):
        g = int(active[step - 1])
        cols = int(starts[g])
        prev = fd[step - 1, :cols]
        cur = prev + 1  # delete x
        idx = np.repeat(row_td[step - 1, :g], width[:g])
        idx += col_node[:cols]
        diag = td.take(idx)
        idx = np.repeat(row_fd[step - 1, :g], width[:g])
        idx += col_fd[:cols]
        forest = fd_flat.take(idx)
        forest += diag  # forest before both subtrees + subtree distance
        np.minimum(cur, forest, out=cur)
        n_path = int(np.searchsorted(on_path, cols))
        special = on_path[:n_path][row_on_path[step - 1, :n_path]]
        if special.size:
            sg = path_gid[:n_path][row_on_path[step - 1, :n_path]]
            relabel = row_label[step - 1, sg] != col_label[special]
            cur[special] = np.minimum(prev[special] + 1, prev[special - 1] + relabel)
        # Insert y: running minimum of value - column, as a log-step (Hillis-Steele) scan,
        # which beats the strictly sequential ``minimum.accumulate`` since segments are short.
        acc, tmp = wide[:cols], spare[:cols]
        np.add(cur, shift[:cols], out=acc)
        for d in hops:
            tmp[:d] = acc[:d]
            np.minimum(acc[d:], acc[:-d], out=tmp[d:])
            acc, tmp = tmp, acc
        np.subtract(acc, shift[:cols], out=fd[step, :cols])
        if special.size:
            values = fd[step, special]
            xs = row_node[step - 1, sg]
            ys = col_node[special]
            td[xs * stride + ys] = values
            td[ys * stride + xs] = values


def _block_distances(canon: _Canon, roots_x: list[int], roots_y: list[int] | None) -> IntArray:
    """Exact distances between the interned trees ``roots_x`` and ``roots_y`` (or ``roots_x``
    with itself when ``roots_y`` is None), sharing all identical subtree pairs."""
    same = roots_y is None
    if roots_y is None:
        roots_y = roots_x
    kx = canon.keyroots(roots_x)
    ky = kx if same else canon.keyroots(roots_y)
    mirror, mapping = canon.mirrored()
    mx = [mapping[r] for r in roots_x]
    my = mx if same else [mapping[r] for r in roots_y]
    mkx = mirror.keyroots(mx)
    mky = mkx if same else mirror.keyroots(my)

    def work(c: _Canon, a: list[int], b: list[int]) -> int:
        return sum(c.size[k] for k in a) * sum(c.size[k] for k in b)

    if work(mirror, mkx, mky) < work(canon, kx, ky):
        canon, roots_x, roots_y, kx, ky = mirror, mx, my, mkx, mky

    keyroots = sorted(set(kx) | set(ky))
    index = {k: i for i, k in enumerate(keyroots)}
    tab = _build_tables(canon, keyroots)
    ix = np.array([index[k] for k in kx], dtype=np.int64)
    iy = np.array([index[k] for k in ky], dtype=np.int64)
    if same:
        a, b = np.triu_indices(len(ix))
        pa, pb = ix[a], ix[b]
    else:
        pa = np.repeat(ix, len(iy))
        pb = np.tile(iy, len(ix))
        lo, hi = np.minimum(pa, pb), np.maximum(pa, pb)
        key = np.unique(lo * len(keyroots) + hi)
        pa, pb = key // len(keyroots), key % len(keyroots)
    # Smaller subtree on the sequential (row) axis, larger one vectorised.
    swap = tab.size[pa] > tab.size[pb]
    rows_k = np.where(swap, pb, pa)
    cols_k = np.where(swap, pa, pb)
    wave = tab.height[rows_k] + tab.height[cols_k]
    order = np.lexsort((-tab.size[rows_k], wave))
    rows_k, cols_k, wave = rows_k[order], cols_k[order], wave[order]

    n_canon = len(canon.size)
    stride = n_canon + 1
    biggest = max(canon.size)
    sentinel = 2 * biggest + 2
    # 16 bits halve the memory traffic as long as forest value + sentinel cannot overflow.
    narrow = 4 * biggest + 8 < 2**15
    td: npt.NDArray[np.signedinteger[Any]] = np.zeros(
        n_canon * stride, dtype=np.int16 if narrow else np.int32
    )
    td[n_canon::stride] = sentinel

    widths = tab.size[cols_k] + 1
    for lo_i, hi_i in _chunks(wave, widths):
        # Re-sort inside the chunk: the prefix trick needs decreasing row counts.
        sub = np.argsort(-tab.size[rows_k[lo_i:hi_i]], kind="stable") + lo_i
        _run_chunk(rows_k[sub], cols_k[sub], tab, td, stride)

    rx = np.array(roots_x, dtype=np.int64)
    ry = np.array(roots_y, dtype=np.int64)
    return td.reshape(n_canon, stride)[np.ix_(rx, ry)].astype(np.int64)


def _chunks(wave: IntArray, widths: IntArray) -> Iterator[tuple[int, int]]:
    """Split the sorted sub-problems into runs within one wave of bounded column count."""
    bounds = np.flatnonzero(np.diff(wave)) + 1
    edges = [0, *bounds.tolist(), len(wave)]
    for lo, hi in itertools.pairwise(edges):
        cum = np.cumsum(widths[lo:hi])
        start = 0
        while start < hi - lo:
            base = cum[start - 1] if start else 0
            stop = int(np.searchsorted(cum, base + _CHUNK_COLUMNS, side="right"))
            stop = max(stop, start + 1)
            yield lo + start, lo + stop
            start = stop


def _distinct_matrix(trees: Sequence[LabelledTree], canon: _Canon, roots: list[int]) -> IntArray:
    """Distance matrix of distinct trees (already interned in ``canon`` as ``roots``), in
    memory-bounded blocks when the population has too many distinct subtrees for one
    subtree-pair table (blocks lose some sharing, so the split only happens when it must)."""
    count = len(trees)
    result = np.zeros((count, count), dtype=np.int64)
    if count < 2:
        return result
    if len(canon.size) <= _MAX_CANONICAL:
        result[...] = _block_distances(canon, roots, None)
        np.fill_diagonal(result, 0)
        return result
    groups: list[list[int]] = [[]]
    part = _Canon()
    for i, tree in enumerate(trees):
        part.add(tree)
        if groups[-1] and len(part.size) > _MAX_CANONICAL // 2:
            groups.append([])
            part = _Canon()
            part.add(tree)
        groups[-1].append(i)
    for gi, ga in enumerate(groups):
        for gb in groups[gi:]:
            block_canon = _Canon()
            rx = [block_canon.add(trees[i]) for i in ga]
            ry = None if ga is gb else [block_canon.add(trees[i]) for i in gb]
            block = _block_distances(block_canon, rx, ry)
            result[np.ix_(ga, gb)] = block
            result[np.ix_(gb, ga)] = block.T
    np.fill_diagonal(result, 0)
    return result


# -------------------------------------------------------------------------- public API


def tree_edit_distance(a: LabelledTree, b: LabelledTree) -> int:
    """Exact unit-cost ordered tree edit distance, identical to ``zss.simple_distance``.

    Small pairs use a pure-Python Zhang-Shasha with cached per-tree arrays (numpy set-up
    would dominate); large or very deep ones go through the batched numpy engine."""
    depth = max(_check_tree(a, "a"), _check_tree(b, "b"))
    canon = _Canon()
    ra, rb = canon.add(a), canon.add(b)
    if ra == rb:
        return 0
    small = canon.size[ra] * canon.size[rb] <= _PYTHON_PAIR_LIMIT
    if small and depth < _SAFE_DEPTH:
        return _zs_distance(_zs_prepare(a), _zs_prepare(b))
    return int(_block_distances(canon, [ra], [rb])[0, 0])


@dataclass
class _Population:
    """A population collapsed to its distinct trees, interned once for the engine."""

    distinct: list[LabelledTree]
    counts: IntArray  # multiplicity of each distinct tree
    where: IntArray  # index into ``distinct`` of every input tree
    canon: _Canon
    roots: list[int]


def _dedupe(trees: Sequence[LabelledTree], name: str) -> _Population:
    # Keyed by interned id rather than by the tuple itself: equal tuples compare recursively,
    # and the interning is needed by the engine anyway.
    canon = _Canon()
    slot: dict[int, int] = {}
    distinct: list[LabelledTree] = []
    roots: list[int] = []
    counts: list[int] = []
    where: list[int] = []
    for i, tree in enumerate(trees):
        _check_tree(tree, f"{name}[{i}]")
        root = canon.add(tree)
        k = slot.setdefault(root, len(distinct))
        if k == len(distinct):
            distinct.append(tree)
            roots.append(root)
            counts.append(0)
        counts[k] += 1
        where.append(k)
    return _Population(
        distinct,
        np.array(counts, dtype=np.int64),
        np.array(where, dtype=np.int64),
        canon,
        roots,
    )


def pairwise_distance_matrix(trees: Sequence[LabelledTree]) -> IntArray:
    """All pairwise distances (``int64``, symmetric, zero diagonal), for callers that want
    more than the mean, e.g. nearest-neighbour novelty.  Duplicates are computed once."""
    pop = _dedupe(trees, "trees")
    matrix = _distinct_matrix(pop.distinct, pop.canon, pop.roots)
    return matrix[np.ix_(pop.where, pop.where)]


def mean_pairwise_distance(trees: Sequence[LabelledTree]) -> float:
    """Population diversity: mean distance over all unordered pairs ``i < j``.

    Identical genomes are collapsed first; pairs of copies contribute zero and each distinct
    pair is weighted by the product of the multiplicities, so the result is exactly the mean
    over the original population.  Fewer than two trees give 0.0."""
    pop = _dedupe(trees, "trees")
    if len(pop.distinct) < 2:
        return 0.0
    matrix = _distinct_matrix(pop.distinct, pop.canon, pop.roots)
    weighted = int(np.triu(matrix * np.outer(pop.counts, pop.counts), 1).sum())
    total = len(trees)
    return weighted / (total * (total - 1) // 2)


# ------------------------------------------------------------------------ random trees

_CAPACITY = {"core": 4, "brick": 5, "hinge": 1}


def random_tree(rng: np.random.Generator, nodes: int) -> LabelledTree:
    """A random genome-like tree (core root, bricks with up to 5 children, hinges with up to
    1), grown by attaching modules to random free slots, for benchmarks and tests."""
    if nodes < 1:
        raise ValueError(f"nodes must be >= 1, got {nodes}")
    labels = ["core"]
    children: list[list[int]] = [[]]
    free = [0]
    while len(labels) < nodes:
        parent = free[int(rng.integers(len(free)))]
        label = "brick" if rng.random() < 0.6 else "hinge"
        labels.append(label)
        children.append([])
        free.append(len(labels) - 1)
        kids = children[parent]
        kids.insert(int(rng.integers(len(kids) + 1)), len(labels) - 1)
        if len(kids) >= _CAPACITY[labels[parent]]:
            free.remove(parent)
    built: list[LabelledTree] = [("", ())] * len(labels)
    for i in range(len(labels) - 1, -1, -1):  # children always have larger indices
        built[i] = (labels[i], tuple(built[c] for c in children[i]))
    return built[0]
