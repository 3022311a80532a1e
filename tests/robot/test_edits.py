"""The paper's insert and remove rules on hand-made trees (body_genotype_direct.py:119-223)."""

import pytest

from robofarm.robot.edits import insert_module, remove_module
from robofarm.robot.genome import Brick, Core, Genome, Hinge
from robofarm.robot.size import genome_size

A = Hinge(amplitude=0.1)
B = Brick(rotation=90)
C = Brick(rotation=180)
D = Hinge(amplitude=0.4)


def _chain(length: int) -> Brick | None:
    chain: Brick | None = None
    for _ in range(length):
        chain = Brick(front=chain)
    return chain


def test_insert_into_a_free_slot_hangs_the_module_there() -> None:
    genome = Genome(core=Core(front=Brick()))
    out = insert_module(genome, ("front",), "up", Hinge(amplitude=0.3))
    assert out == Genome(core=Core(front=Brick(up=Hinge(amplitude=0.3))))


def test_insert_into_an_occupied_slot_moves_the_subtree_onto_the_new_front() -> None:
    genome = Genome(core=Core(sides=Brick(left=A)))
    assert insert_module(genome, (), "sides", Hinge(amplitude=0.9)) == Genome(
        core=Core(sides=Hinge(amplitude=0.9, front=Brick(left=A)))
    )
    assert insert_module(genome, ("sides",), "left", Brick(rotation=270)) == Genome(
        core=Core(sides=Brick(left=Brick(rotation=270, front=A)))
    )


def test_insert_refuses_a_slot_the_node_lacks() -> None:
    with pytest.raises(ValueError, match="slot: a hinge has no slot 'left'"):
        insert_module(Genome(core=Core(front=Hinge())), ("front",), "left", Brick())
    with pytest.raises(ValueError, match=r"path: no module at core\.back"):
        insert_module(Genome(), ("back",), "front", Brick())


def test_a_removed_hinges_child_takes_its_place_everywhere() -> None:
    assert remove_module(Genome(core=Core(back=Hinge(front=B))), ("back",)) == Genome(
        core=Core(back=B)
    )
    under_brick = Genome(core=Core(front=Brick(up=Hinge(front=C))))
    assert remove_module(under_brick, ("front", "up")) == Genome(core=Core(front=Brick(up=C)))
    under_hinge = Genome(core=Core(front=Hinge(front=Hinge(front=C))))
    assert remove_module(under_hinge, ("front", "front")) == Genome(core=Core(front=Hinge(front=C)))


def test_under_a_hinge_only_a_removed_bricks_front_child_stays() -> None:
    genome = Genome(core=Core(sides=Hinge(front=Brick(front=A, left=B, up=C))))
    assert remove_module(genome, ("sides", "front")) == Genome(core=Core(sides=Hinge(front=A)))


def test_under_a_brick_children_go_to_the_free_slot_of_their_own_name() -> None:
    # The removed brick sat on the parent's left: its left child takes that slot, its up
    # child the parent's free up, and its front child is dropped (the parent's front is taken).
    genome = Genome(core=Core(front=Brick(front=D, left=Brick(front=A, left=B, up=C))))
    assert remove_module(genome, ("front", "left")) == Genome(
        core=Core(front=Brick(front=D, left=B, up=C))
    )


def test_under_the_core_a_bricks_children_go_by_the_papers_slot_names() -> None:
    # The paper's core calls robofarm's back and front "left" and "right" and its mirrored
    # pair "front-back": a removed brick's front child lands in sides, its right child on the
    # core's front (the removed brick's own slot here), its left child on back if free.
    genome = Genome(core=Core(front=Brick(front=A, left=B, right=C, down=D), back=Hinge()))
    assert remove_module(genome, ("front",)) == Genome(core=Core(front=C, back=Hinge(), sides=A))
    from_sides = Genome(core=Core(sides=Brick(front=A, left=B, up=C)))
    assert remove_module(from_sides, ("sides",)) == Genome(core=Core(back=B, sides=A))


def test_a_removal_can_grow_the_genome_past_the_size_rule() -> None:
    # A subtree moved into sides is built twice: size 21 becomes 30. The paper keeps every
    # removal (body_genotype_direct.py:427-438), so mutation does too.
    genome = Genome(core=Core(front=Brick(front=_chain(10)), back=_chain(9)))
    assert genome_size(genome) == 21
    out = remove_module(genome, ("front",))
    assert out == Genome(core=Core(back=_chain(9), sides=_chain(10)))
    assert genome_size(out) == 30


def test_remove_refuses_the_core_and_empty_slots() -> None:
    with pytest.raises(ValueError, match="path: the core cannot be removed"):
        remove_module(Genome(), ())
    with pytest.raises(ValueError, match=r"path: no module at core\.sides"):
        remove_module(Genome(), ("sides",))
