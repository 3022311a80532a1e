"""The fast diversity metric must agree exactly with zss on every pair, so most tests here
compare against the reference rather than against hand-computed numbers."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import zss
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robofarm.coordinator import diversity
from robofarm.coordinator.diversity import (
    LabelledTree,
    mean_pairwise_distance,
    pairwise_distance_matrix,
    random_tree,
    to_zss,
    tree_edit_distance,
)

LABELS = ("core", "brick", "hinge")


def unit_label_dist(a: str, b: str) -> int:
    # Passed explicitly: zss silently switches to string edit distance when the optional
    # ``editdistance`` package is installed, which is not the unit-cost metric we need.
    return 0 if a == b else 1


def reference(a: LabelledTree, b: LabelledTree) -> int:
    value = zss.simple_distance(to_zss(a), to_zss(b), label_dist=unit_label_dist)
    assert value == int(value)
    return int(value)


def mirror(tree: LabelledTree) -> LabelledTree:
    return (tree[0], tuple(mirror(c) for c in reversed(tree[1])))


def chain(length: int, label: str = "hinge") -> LabelledTree:
    tree: LabelledTree = (label, ())
    for _ in range(length - 1):
        tree = (label, (tree,))
    return tree


def size(tree: LabelledTree) -> int:
    return 1 + sum(size(c) for c in tree[1])


def trees_strategy(max_leaves: int = 8) -> st.SearchStrategy[LabelledTree]:
    labels = st.sampled_from((*LABELS, "x"))
    leaf = st.builds(lambda label: (label, ()), labels)
    return st.recursive(
        leaf,
        lambda kids: st.tuples(labels, st.lists(kids, max_size=4).map(tuple)),
        max_leaves=max_leaves,
    )


# ------------------------------------------------------------------- exactness vs zss


def test_matches_zss_on_random_pairs() -> None:
    rng = np.random.default_rng(20240613)
    trees = [random_tree(rng, int(rng.integers(1, 19))) for _ in range(64)]
    trees += [trees[3], trees[10]]  # duplicates inside the batch
    matrix = pairwise_distance_matrix(trees)
    assert matrix.shape == (len(trees), len(trees))
    checked = 0
    for i, j in itertools.combinations(range(len(trees)), 2):
        expected = reference(trees[i], trees[j])
        assert matrix[i, j] == expected, (i, j)
        assert matrix[j, i] == expected
        assert tree_edit_distance(trees[i], trees[j]) == expected, (i, j)
        checked += 1
    assert checked > 2000


def test_matches_zss_with_non_genome_labels_and_wide_nodes() -> None:
    rng = np.random.default_rng(7)
    labels = ["a", "b", "c", "d"]

    def wide(n: int) -> LabelledTree:
        nodes: list[tuple[str, list[int]]] = [(labels[int(rng.integers(4))], [])]
        while len(nodes) < n:
            parent = int(rng.integers(len(nodes)))
            nodes.append((labels[int(rng.integers(4))], []))
            nodes[parent][1].append(len(nodes) - 1)

        def build(i: int) -> LabelledTree:
            return (nodes[i][0], tuple(build(c) for c in nodes[i][1]))

        return build(0)

    trees = [wide(int(rng.integers(1, 14))) for _ in range(30)]
    matrix = pairwise_distance_matrix(trees)
    for i, j in itertools.combinations(range(len(trees)), 2):
        assert matrix[i, j] == reference(trees[i], trees[j]), (i, j)


def test_large_pairs_use_engine_and_match_zss() -> None:
    rng = np.random.default_rng(11)
    for n_a, n_b in [(70, 64), (120, 40), (66, 66)]:
        a, b = random_tree(rng, n_a), random_tree(rng, n_b)
        assert size(a) * size(b) > diversity._PYTHON_PAIR_LIMIT
        assert tree_edit_distance(a, b) == reference(a, b)


def test_mirrored_population_matches_zss() -> None:
    # A population and its mirror image: the engine picks the left-path decomposition for one
    # and the mirrored (right-path) one for the other, so both code paths are compared.
    rng = np.random.default_rng(3)
    base = [random_tree(rng, int(rng.integers(5, 16))) for _ in range(16)]
    tail: LabelledTree = ("brick", (chain(4), chain(3), ("hinge", ())))
    right_heavy: list[LabelledTree] = [("core", (t, tail)) for t in base]
    for population in (right_heavy, [mirror(t) for t in right_heavy]):
        matrix = pairwise_distance_matrix(population)
        for i, j in itertools.combinations(range(len(population)), 2):
            assert matrix[i, j] == reference(population[i], population[j]), (i, j)


def test_blocked_and_chunked_paths_agree(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(5)
    trees = [random_tree(rng, int(rng.integers(3, 21))) for _ in range(40)]
    expected = pairwise_distance_matrix(trees)
    monkeypatch.setattr(diversity, "_MAX_CANONICAL", 60)  # forces many blocks
    monkeypatch.setattr(diversity, "_CHUNK_COLUMNS", 50)  # forces many chunks
    np.testing.assert_array_equal(pairwise_distance_matrix(trees), expected)
    for i, j in [(0, 1), (5, 30), (12, 39)]:
        assert expected[i, j] == reference(trees[i], trees[j])


def test_deep_chains_do_not_recurse() -> None:
    assert tree_edit_distance(chain(1500), chain(1490)) == 10
    assert tree_edit_distance(chain(1200), chain(1200)) == 0
    assert mean_pairwise_distance([chain(1200), chain(1200), chain(1195)]) == pytest.approx(10 / 3)


# ------------------------------------------------------------------ metric properties


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(trees_strategy(), trees_strategy())
def test_hypothesis_equals_zss(a: LabelledTree, b: LabelledTree) -> None:
    expected = reference(a, b)
    assert tree_edit_distance(a, b) == expected
    assert pairwise_distance_matrix([a, b])[0, 1] == expected


@settings(max_examples=100, deadline=None)
@given(trees_strategy(), trees_strategy())
def test_symmetry_and_identity(a: LabelledTree, b: LabelledTree) -> None:
    assert tree_edit_distance(a, b) == tree_edit_distance(b, a)
    assert tree_edit_distance(a, a) == 0
    assert (tree_edit_distance(a, b) == 0) == (a == b)


@settings(max_examples=100, deadline=None)
@given(trees_strategy(5), trees_strategy(5), trees_strategy(5))
def test_triangle_inequality(a: LabelledTree, b: LabelledTree, c: LabelledTree) -> None:
    assert tree_edit_distance(a, c) <= tree_edit_distance(a, b) + tree_edit_distance(b, c)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(trees_strategy(6), min_size=2, max_size=8))
def test_hypothesis_population_mean_equals_zss(population: list[LabelledTree]) -> None:
    pairs = list(itertools.combinations(population, 2))
    brute = sum(reference(a, b) for a, b in pairs) / len(pairs)
    assert mean_pairwise_distance(population) == pytest.approx(brute, rel=1e-12)


# ------------------------------------------------------------------- population mean


def test_mean_with_duplicates_equals_brute_force_zss() -> None:
    rng = np.random.default_rng(42)
    distinct = [random_tree(rng, int(rng.integers(4, 15))) for _ in range(6)]
    population = [distinct[i] for i in (0, 1, 1, 2, 3, 3, 3, 4, 5, 0, 5, 2)]
    pairs = list(itertools.combinations(population, 2))
    brute = sum(reference(a, b) for a, b in pairs) / len(pairs)
    assert mean_pairwise_distance(population) == brute


def test_matrix_expands_duplicates() -> None:
    a = ("core", (("brick", ()),))
    b = ("core", (("hinge", ()), ("brick", ())))
    matrix = pairwise_distance_matrix([a, b, a])
    np.testing.assert_array_equal(matrix, [[0, 1, 0], [1, 0, 1], [0, 1, 0]])


def test_edge_cases() -> None:
    tree = ("core", (("brick", (("hinge", ()),)),))
    assert mean_pairwise_distance([]) == 0.0
    assert mean_pairwise_distance([tree]) == 0.0
    assert mean_pairwise_distance([tree] * 7) == 0.0
    other = ("core", ())
    assert mean_pairwise_distance([tree, other]) == 2.0
    assert mean_pairwise_distance((tree, tree, other)) == pytest.approx(4 / 3)
    assert pairwise_distance_matrix([]).shape == (0, 0)
    assert tree_edit_distance(("core", ()), ("brick", ())) == 1
    assert tree_edit_distance(("core", ()), ("core", ())) == 0


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ((1, ()), "label that is not a str"),
        (("core", [("brick", ())]), "children must be a tuple"),
        (("core", (("brick", (), ()),)), r"a\[1\]\[0\] must be a \(label, children\)"),
        (("core", (("brick", ((None, ()),)),)), r"a\[1\]\[0\]\[1\]\[0\] has a label"),
        ("core", "must be a"),
    ],
)
def test_malformed_trees_raise_value_error(bad: object, message: str) -> None:
    good = ("core", ())
    with pytest.raises(ValueError, match=message):
        tree_edit_distance(bad, good)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^b"):
        tree_edit_distance(good, bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^trees\[1\]"):
        mean_pairwise_distance([good, bad])  # type: ignore[list-item]
    with pytest.raises(ValueError, match=r"^trees\[0\]"):
        pairwise_distance_matrix([bad])  # type: ignore[list-item]


# --------------------------------------------------------------------- helpers / bench


def test_random_tree_respects_module_capacities() -> None:
    rng = np.random.default_rng(0)
    capacity = {"core": 4, "brick": 5, "hinge": 1}
    for n in (1, 2, 10, 20, 40):
        tree = random_tree(rng, n)
        assert size(tree) == n
        assert tree[0] == "core"
        stack = [tree]
        while stack:
            label, kids = stack.pop()
            assert len(kids) <= capacity[label]
            stack.extend(kids)
    assert random_tree(np.random.default_rng(1), 12) == random_tree(np.random.default_rng(1), 12)
    with pytest.raises(ValueError, match="nodes"):
        random_tree(rng, 0)


def test_to_zss_round_trip_shape() -> None:
    tree = ("core", (("brick", (("hinge", ()),)), ("hinge", ())))
    node = to_zss(tree)
    assert node.label == "core"
    assert [c.label for c in node.children] == ["brick", "hinge"]
    assert node.children[0].children[0].label == "hinge"
