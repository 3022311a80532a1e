"""The paper's top-down tree edit distance: hand-computed cases, the paper's own numbers on
recorded genomes, a plain recursive definition on random trees, and the properties that the
measure was checked to have (symmetry, identity, triangle inequality, never below zss on the
same ordered trees; on genomes it can be below zss, whose core children are in another order).
"""

from __future__ import annotations

import functools
import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robofarm import robot
from robofarm.coordinator import paper_ted
from robofarm.coordinator.diversity import (
    LabelledTree,
    pairwise_distance_matrix,
    random_tree,
    tree_edit_distance,
)
from robofarm.coordinator.paper_ted import (
    diversity_paper,
    mean_paper_distance,
    paper_distance_matrix,
    paper_tree,
    paper_tree_edit_distance,
)
from robofarm.robot import Brick, Core, Genome, Hinge

GOLDEN = Path(__file__).parent / "data" / "paper_ted_golden.json"


def size(tree: LabelledTree) -> int:
    count, stack = 0, [tree]
    while stack:  # iterative: the deep-chain test's trees are deeper than the recursion limit
        count += 1
        stack.extend(stack.pop()[1])
    return count


@functools.cache
def definition(a: LabelledTree, b: LabelledTree) -> int:
    """The measure as the paper's text of it reads, written out plainly: root relabel, then an
    edit distance over the two child sequences (whole subtrees deleted or inserted at their
    size, matched children at their own distance)."""
    row = [0]
    for kid in b[1]:
        row.append(row[-1] + size(kid))
    for x in a[1]:
        below = [row[0] + size(x)]
        for j, y in enumerate(b[1]):
            below.append(min(row[j + 1] + size(x), below[j] + size(y), row[j] + definition(x, y)))
        row = below
    return int(a[0] != b[0]) + row[-1]


def trees_strategy(max_leaves: int = 8) -> st.SearchStrategy[LabelledTree]:
    labels = st.sampled_from(("core", "brick", "hinge", "x"))
    leaf = st.builds(lambda label: (label, ()), labels)
    return st.recursive(
        leaf,
        lambda kids: st.tuples(labels, st.lists(kids, max_size=5).map(tuple)),
        max_leaves=max_leaves,
    )


B: LabelledTree = ("brick", ())
H: LabelledTree = ("hinge", ())


# ----------------------------------------------------------------------- hand-computed


@pytest.mark.parametrize(
    ("a", "b", "expected"),
    [
        (("core", ()), ("core", ()), 0),
        (("core", ()), ("brick", ()), 1),  # root relabel
        (("core", (B,)), ("core", ()), 1),  # a leaf deleted
        (("core", (("brick", (H, H)),)), ("core", ()), 3),  # a subtree deleted at its size
        (("core", (B,)), ("core", (H,)), 1),  # relabel beats delete + insert (2)
        (("core", (("hinge", (B,)),)), ("core", (("brick", (H,)),)), 2),
        # zss inserts the hinge alone (1); top-down matches brick with hinge[brick] (2)
        (("core", (B,)), ("core", (("hinge", (B,)),)), 2),
        (("core", (B, H)), ("core", (H, B)), 2),  # ordered: no swap
        (("core", (B, H, B)), ("core", (H, B)), 1),  # align the common run, delete one
        # insert the hinge in front, keep the big brick, delete the trailing hinge (not 8)
        (("core", (("brick", (H, H, H)), H)), ("core", (H, ("brick", (H, H, H)))), 2),
    ],
)
def test_hand_computed(a: LabelledTree, b: LabelledTree, expected: int) -> None:
    assert paper_tree_edit_distance(a, b) == expected
    assert paper_tree_edit_distance(b, a) == expected
    assert definition(a, b) == expected


def test_paper_tree_child_order_and_sides_once() -> None:
    genome = Genome(
        core=Core(front=Brick(), back=Hinge(), sides=Brick(up=Hinge(), left=Brick())),
        mirror_phase="opposite",
    )
    # core: back, front, sides (the paper's left, right, front/back); brick: front, left,
    # right, up, down; the mirrored side is one subtree
    assert paper_tree(genome) == ("core", (H, B, ("brick", (B, H))))
    assert robot.labelled_tree(genome) == ("core", (B, H, ("brick", (B, H))))


def test_core_order_changes_the_distance_between_genomes() -> None:
    # front=brick, back=hinge is (hinge, brick) in the paper's order, as is front=hinge,
    # sides=brick: the same ordered tree there, two relabels apart in slot order
    a = Genome(core=Core(front=Brick(), back=Hinge()))
    b = Genome(core=Core(front=Hinge(), sides=Brick()))
    assert diversity_paper([a, b]) == 0.0
    assert tree_edit_distance(robot.labelled_tree(a), robot.labelled_tree(b)) == 2


def test_genome_includes_modules_that_cannot_be_built() -> None:
    # Bricks turning left three times come back to the core's cell: the third left brick and
    # its child cannot be built, but they are genome, and diversity is of the genome tree
    curl = Brick(left=Brick(left=Brick(left=Brick(left=Brick()))))
    genome = Genome(core=Core(front=curl))
    assert size(paper_tree(genome)) == 6
    assert diversity_paper([genome, Genome()]) == 5.0


# ---------------------------------------------------------------- the paper's own code


def test_equals_paper_ted_on_recorded_genomes() -> None:
    golden = json.loads(GOLDEN.read_text())
    names = list(golden["genomes"])
    trees = [paper_tree(robot.from_dict(golden["genomes"][n])) for n in names]
    matrix = paper_distance_matrix(trees)
    where = {n: i for i, n in enumerate(names)}
    assert len(golden["distances"]) == len(names) * (len(names) - 1) // 2
    for a, b, expected in golden["distances"]:
        assert matrix[where[a], where[b]] == expected, (a, b)


# ----------------------------------------------------------- against the definition


def test_matches_definition_on_random_trees() -> None:
    rng = np.random.default_rng(20250101)
    trees = [random_tree(rng, int(rng.integers(1, 22))) for _ in range(60)]
    trees += [trees[2], trees[7]]  # duplicates
    matrix = paper_distance_matrix(trees)
    for i, j in itertools.combinations(range(len(trees)), 2):
        assert matrix[i, j] == definition(trees[i], trees[j]), (i, j)
        assert matrix[j, i] == matrix[i, j]
    assert (np.diag(matrix) == 0).all()


def test_sparse_table_and_small_chunks_agree(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(9)
    trees = [random_tree(rng, int(rng.integers(2, 21))) for _ in range(40)]
    expected = paper_distance_matrix(trees)
    monkeypatch.setattr(paper_ted, "_DENSE_LIMIT", 0)  # sorted codes + binary search
    monkeypatch.setattr(paper_ted, "_CHUNK_PAIRS", 7)  # many chunks per level and wave
    np.testing.assert_array_equal(paper_distance_matrix(trees), expected)


def test_deep_chains_do_not_recurse() -> None:
    def chain(n: int) -> LabelledTree:
        tree: LabelledTree = ("hinge", ())
        for _ in range(n - 1):
            tree = ("hinge", (tree,))
        return tree

    assert paper_tree_edit_distance(chain(1500), chain(1490)) == 10
    long = functools.reduce(lambda t, _: Hinge(front=t), range(2000), Hinge())
    assert size(paper_tree(Genome(core=Core(front=long)))) == 2002


def test_mean_weights_duplicates_and_edge_cases() -> None:
    rng = np.random.default_rng(4)
    distinct = [random_tree(rng, int(rng.integers(4, 16))) for _ in range(5)]
    population = [distinct[i] for i in (0, 1, 1, 2, 3, 3, 3, 4, 0)]
    pairs = list(itertools.combinations(population, 2))
    assert mean_paper_distance(population) == sum(definition(a, b) for a, b in pairs) / len(pairs)
    assert mean_paper_distance([]) == 0.0
    assert mean_paper_distance([distinct[0]]) == 0.0
    assert mean_paper_distance([distinct[0]] * 5) == 0.0
    with pytest.raises(ValueError, match=r"trees\[1\]"):
        mean_paper_distance([distinct[0], ("brick", [])])  # type: ignore[list-item]


# ------------------------------------------------------------------------- properties


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(trees_strategy(), trees_strategy())
def test_hypothesis_equals_definition(a: LabelledTree, b: LabelledTree) -> None:
    assert paper_tree_edit_distance(a, b) == definition(a, b)


@settings(max_examples=100, deadline=None)
@given(trees_strategy(), trees_strategy())
def test_symmetry_identity_and_bounds(a: LabelledTree, b: LabelledTree) -> None:
    d = paper_tree_edit_distance(a, b)
    assert d == paper_tree_edit_distance(b, a)
    assert paper_tree_edit_distance(a, a) == 0
    assert (d == 0) == (a == b)
    # never below zss (every top-down script is an edit script), never above deleting all
    # of one tree's children and inserting the other's
    assert tree_edit_distance(a, b) <= d <= int(a[0] != b[0]) + size(a) - 1 + size(b) - 1


@settings(max_examples=100, deadline=None)
@given(trees_strategy(5), trees_strategy(5), trees_strategy(5))
def test_triangle_inequality(a: LabelledTree, b: LabelledTree, c: LabelledTree) -> None:
    ab, bc, ac = (paper_tree_edit_distance(x, y) for x, y in ((a, b), (b, c), (a, c)))
    assert ac <= ab + bc


def test_population_at_least_zss_on_same_trees() -> None:
    rng = np.random.default_rng(12)
    trees = [random_tree(rng, int(rng.integers(10, 21))) for _ in range(50)]
    paper, zss = paper_distance_matrix(trees), pairwise_distance_matrix(trees)
    assert (paper >= zss).all()
    assert paper.sum() > zss.sum()
