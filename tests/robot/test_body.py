import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robofarm import robot
from robofarm.robot import Body, Brick, Core, Genome, Hinge, UnbuiltModule
from tests.robot.strategies import genomes

MIRROR = np.diag([1, -1, 1])


def _brick_chain(length: int) -> Brick | None:
    chain: Brick | None = None
    for _ in range(length):
        chain = Brick(front=chain)
    return chain


def test_sides_subtree_is_built_twice_and_sizes_count_both() -> None:
    genome = Genome(core=Core(front=Hinge(), sides=Hinge(front=Brick())))
    body = robot.develop(genome)
    assert body.size == robot.genome_size(genome) == robot.body_size(genome) == 6
    assert body.hinge_count == robot.genome_hinge_count(genome) == 3
    assert body.parameter_pairs == 2  # the mirrored hinge shares its pair
    assert body.unbuilt == ()


def test_hinge_indices_follow_the_parameter_order() -> None:
    genome = Genome(
        core=Core(front=Hinge(amplitude=0.1), back=Hinge(amplitude=0.2), sides=Hinge(amplitude=0.3))
    )
    body = robot.develop(genome)
    by_path = {m.path: m.hinge_index for m in body.modules if m.kind == "hinge"}
    assert by_path == {
        "core.front": 0,
        "core.back": 1,
        "core.sides": 2,
        "core.sides (mirror copy)": 2,
    }
    assert robot.parameters(genome)[0::2] == (0.1, 0.2, 0.3)


def test_a_module_whose_cell_is_taken_is_skipped_and_named() -> None:
    # core.front.left and core.sides.right both lie at (1, 1, 0); the builder meets core.front's
    # children first (core order back, front, sides), so the sides copy is skipped. Its mirror
    # copy lands at (1, -1, 0), which is free: the body is no longer symmetric.
    genome = Genome(core=Core(front=Brick(left=Brick()), sides=Brick(right=Brick())))
    body = robot.develop(genome)
    assert body.unbuilt == (
        UnbuiltModule(
            path="core.sides.right",
            kind="brick",
            reason="cell taken",
            cell=(1, 1, 0),
            taken_by="core.front.left",
        ),
    )
    assert [m.path for m in body.modules] == [
        "core",
        "core.front",
        "core.front.left",
        "core.sides",
        "core.sides (mirror copy)",
        "core.sides.right (mirror copy)",
    ]
    assert body.size == 6 and robot.genome_size(genome) == 7


def test_the_skipped_modules_subtree_is_skipped_too() -> None:
    # core.back.right and core.sides.left both want (-1, 1, 0), both at depth 2: core.back is
    # built before core.sides, so core.sides.left and everything under it are not built.
    genome = Genome(
        core=Core(
            back=Brick(right=Brick()),
            sides=Brick(left=Brick(front=Hinge(front=Brick()), up=Brick())),
        )
    )
    body = robot.develop(genome)
    assert [(u.path, u.reason, u.cell, u.taken_by) for u in body.unbuilt] == [
        ("core.sides.left", "cell taken", (-1, 1, 0), "core.back.right"),
        ("core.sides.left.front", "parent not built", None, None),
        ("core.sides.left.front.front", "parent not built", None, None),
        ("core.sides.left.up", "parent not built", None, None),
    ]
    mirror_copy = {m.path for m in body.modules if m.mirrored}
    assert mirror_copy == {
        "core.sides (mirror copy)",
        "core.sides.left (mirror copy)",
        "core.sides.left.front (mirror copy)",
        "core.sides.left.front.front (mirror copy)",
        "core.sides.left.up (mirror copy)",
    }
    assert body.hinge_count == 1 and body.parameter_pairs == 1
    assert body.size + len(body.unbuilt) == robot.genome_size(genome) == 13


def test_core_back_is_built_before_core_front() -> None:
    # Both .up.up chains end at (0, 0, 1), above the core, at the same depth: the paper's core
    # meets its left child (robofarm's back) before its right one (robofarm's front).
    up_up = Brick(up=Brick(up=Brick()))
    genome = Genome(core=Core(front=up_up, back=up_up))
    body = robot.develop(genome)
    assert [(u.path, u.cell, u.taken_by) for u in body.unbuilt] == [
        ("core.front.up.up", (0, 0, 1), "core.back.up.up")
    ]


def test_a_collision_inside_sides_is_resolved_alike_on_both_copies() -> None:
    # Inside sides, .left.right.right and .right.left.left meet at (0, 2, 0) at the same depth.
    # The builder takes a brick's children in genome slot order also in the mirror copy
    # (where genome left lies on the physical right), so the same genome module wins twice.
    left, right = Brick(right=Brick(right=Brick())), Brick(left=Brick(left=Brick()))
    genome = Genome(core=Core(sides=Brick(left=left, right=right)))
    body = robot.develop(genome)
    assert [(u.path, u.cell) for u in body.unbuilt] == [
        ("core.sides.right.left.left", (0, 2, 0)),
        ("core.sides.right.left.left (mirror copy)", (0, -2, 0)),
    ]


def test_unbuilt_modules_are_described_in_one_line() -> None:
    genome = Genome(
        core=Core(
            back=Brick(right=Brick()),
            sides=Brick(left=Brick(front=Hinge(front=Brick()), up=Brick())),
        )
    )
    assert robot.describe_unbuilt(robot.develop(genome).unbuilt) == (
        "4 genome modules not built: core.sides.left (cell taken by core.back.right), "
        "and 3 below them"
    )
    capped = robot.develop(Genome(core=Core(front=_brick_chain(21))))
    assert robot.describe_unbuilt(capped.unbuilt) == (
        "1 genome module not built: core" + ".front" * 21 + " (size cap)"
    )
    assert robot.describe_unbuilt(robot.develop(Genome()).unbuilt) == ""


def test_the_builder_goes_breadth_first_so_a_shallow_module_wins_over_a_deep_one() -> None:
    # core.front.left.left (depth 3) and core.sides (depth 1) compete for (0, 1, 0). A
    # depth-first builder would give it to the deep one, the paper's queue to the shallow one.
    genome = Genome(core=Core(front=Brick(left=Brick(left=Brick())), sides=Brick()))
    body = robot.develop(genome)
    assert [(u.path, u.taken_by) for u in body.unbuilt] == [("core.front.left.left", "core.sides")]


def test_the_body_stops_at_21_modules_and_both_mirror_copies_grow_together() -> None:
    genome = Genome(core=Core(sides=_brick_chain(11)))  # 1 + 2 * 11 = 23 genome modules
    body = robot.develop(genome)
    assert body.size == robot.MAX_BUILT_MODULES == 21
    deepest = "core.sides" + ".front" * 10
    assert [(u.path, u.reason) for u in body.unbuilt] == [
        (deepest, "size cap"),
        (deepest + " (mirror copy)", "size cap"),
    ]
    assert sum(m.mirrored for m in body.modules) == 10  # breadth first: 10 levels each side


def test_the_first_module_over_the_cap_is_named_and_its_subtree_follows() -> None:
    genome = Genome(core=Core(front=_brick_chain(24)))
    body = robot.develop(genome)
    assert body.size == 21
    reasons = [u.reason for u in body.unbuilt]
    assert reasons == ["size cap"] + ["parent not built"] * 3
    assert body.unbuilt[0].path == "core" + ".front" * 21
    small = robot.develop(genome, max_modules=5)
    assert small.size == 5 and len(small.unbuilt) == 20


def test_max_modules_is_validated_by_name() -> None:
    with pytest.raises(ValueError, match="max_modules: must be at least 1"):
        robot.develop(Genome(), max_modules=0)


def test_modules_keep_the_depth_first_listing_order() -> None:
    # The worker numbers its MuJoCo bodies by this order, so bodies without collisions keep
    # the order they had: front, back, sides, then the mirror copy, each subtree in slot order.
    genome = Genome(
        core=Core(
            front=Brick(left=Hinge(), right=Brick()),
            back=Hinge(front=Brick()),
            sides=Brick(front=Hinge(), left=Brick()),
        )
    )
    body = robot.develop(genome)
    assert [m.path for m in body.modules] == [
        "core",
        "core.front",
        "core.front.left",
        "core.front.right",
        "core.back",
        "core.back.front",
        "core.sides",
        "core.sides.front",
        "core.sides.left",
        "core.sides (mirror copy)",
        "core.sides.front (mirror copy)",
        "core.sides.left (mirror copy)",
    ]
    assert [m.parent for m in body.modules] == [None, 0, 1, 1, 0, 4, 0, 6, 6, 0, 9, 9]
    assert [m.slot for m in body.modules][9:] == ["right", "front", "right"]


def _check_body(genome: Genome, body: Body) -> None:
    cells = [m.cell for m in body.modules]
    assert len(set(cells)) == len(cells), "two built modules share a cell"
    assert body.size <= robot.MAX_BUILT_MODULES
    assert body.size + len(body.unbuilt) == robot.genome_size(genome)
    assert [m.index for m in body.modules] == list(range(body.size))
    for m in body.modules[1:]:
        assert m.parent is not None and m.parent < m.index
        parent_cell = body.modules[m.parent].cell
        assert sum(abs(a - b) for a, b in zip(m.cell, parent_cell, strict=True)) == 1
    by_path = {m.path: m for m in body.modules}
    built_paths = set(by_path)
    for u in body.unbuilt:
        assert u.path not in built_paths
        if u.reason == "cell taken":
            assert u.taken_by is not None and by_path[u.taken_by].cell == u.cell
        elif u.reason == "size cap":
            assert body.size == robot.MAX_BUILT_MODULES
        else:
            assert u.reason == "parent not built" and u.cell is None


@settings(max_examples=300, deadline=None)
@given(genomes)
def test_any_genome_develops_without_sharing_a_cell(genome: Genome) -> None:
    _check_body(genome, robot.develop(genome))


@settings(max_examples=100, deadline=None)
@given(st.integers(min_value=0, max_value=2**32 - 1), st.integers(min_value=0, max_value=30))
def test_generated_genomes_develop_and_mirror_copies_reflect(seed: int, steps: int) -> None:
    rng = np.random.default_rng(seed)
    genome = robot.random_genome(rng)
    for _ in range(steps):
        genome = robot.mutate(genome, rng)
    body = robot.develop(genome)
    _check_body(genome, body)
    left = {m.path: m for m in body.modules if m.path.startswith("core.sides") and not m.mirrored}
    right = {m.path.removesuffix(" (mirror copy)"): m for m in body.modules if m.mirrored}
    for path in left.keys() & right.keys():
        m, twin = left[path], right[path]
        assert twin.kind == m.kind
        assert twin.hinge_index == m.hinge_index
        assert twin.cell == (m.cell[0], -m.cell[1], m.cell[2])
        # Reflected frame, made right-handed again by flipping the local y axis.
        assert (twin.matrix() == MIRROR @ m.matrix() @ MIRROR).all()


def test_orientation_matrices_are_rotations() -> None:
    genome = robot.random_genome(np.random.default_rng(3))
    for m in robot.develop(genome).modules:
        r = m.matrix()
        assert (r @ r.T == np.eye(3, dtype=int)).all()
        assert round(np.linalg.det(r)) == 1


def test_labelled_tree_skips_empty_slots_in_slot_order() -> None:
    genome = Genome(core=Core(back=Brick(up=Hinge(), left=Brick()), sides=Hinge()))
    assert robot.labelled_tree(genome) == (
        "core",
        (("brick", (("brick", ()), ("hinge", ()))), ("hinge", ())),
    )
