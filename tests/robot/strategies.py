"""Hypothesis strategies for genome trees of any shape, collisions and all.

Operators only produce trees their own rules reach; these cover every tree the format can
hold, which is what ``develop`` and the JSON format have to take.
"""

from __future__ import annotations

from hypothesis import strategies as st

from robofarm.robot import Brick, Core, Genome, Hinge, Module
from robofarm.robot.genome import ROTATIONS

rotations = st.sampled_from(ROTATIONS)
units = st.floats(min_value=0.0, max_value=1.0)


def _brick(kids: st.SearchStrategy[Module | None]) -> st.SearchStrategy[Module]:
    return st.builds(
        Brick, rotation=rotations, front=kids, left=kids, right=kids, up=kids, down=kids
    )


def _hinge(kids: st.SearchStrategy[Module | None]) -> st.SearchStrategy[Module]:
    return st.builds(Hinge, rotation=rotations, amplitude=units, phase=units, front=kids)


leaves: st.SearchStrategy[Module] = _brick(st.none()) | _hinge(st.none())
modules: st.SearchStrategy[Module] = st.recursive(
    leaves, lambda kids: _brick(st.none() | kids) | _hinge(st.none() | kids), max_leaves=25
)
slots = st.none() | modules
genomes: st.SearchStrategy[Genome] = st.builds(
    Genome,
    core=st.builds(Core, front=slots, back=slots, sides=slots),
    mirror_phase=st.sampled_from(["same", "opposite"]),
)
