import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import robot
from robot import Brick, Core, Genome, Hinge

MIRROR = np.diag([1, -1, 1])


def test_sides_subtree_is_built_twice_and_sizes_count_both() -> None:
    genome = Genome(core=Core(front=Hinge(), sides=Hinge(front=Brick())))
    body = robot.develop(genome)
    assert body.size == robot.body_size(genome) == 6
    assert body.hinge_count == 3
    assert body.parameter_pairs == 2  # the mirrored hinge shares its pair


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


@settings(max_examples=80, deadline=None)
@given(st.integers(min_value=0, max_value=2**32 - 1))
def test_mirror_copy_is_the_reflection_of_the_left_copy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    genome = robot.random_genome(rng)
    for _ in range(int(rng.integers(0, 4))):
        genome = robot.mutate(genome, rng)
    body = robot.develop(genome)
    left = [m for m in body.modules if m.path.startswith("core.sides") and not m.mirrored]
    right = [m for m in body.modules if m.mirrored]
    assert len(left) == len(right)
    right_by_path = {m.path.removesuffix(" (mirror copy)"): m for m in right}
    for m in left:
        twin = right_by_path[m.path]
        assert twin.kind == m.kind
        assert twin.hinge_index == m.hinge_index
        assert twin.cell == (m.cell[0], -m.cell[1], m.cell[2])
        # Reflected frame, made right-handed again by flipping the local y axis.
        expected = MIRROR @ m.matrix() @ MIRROR
        assert (twin.matrix() == expected).all()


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
