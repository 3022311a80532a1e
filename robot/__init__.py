"""What a robot is: genome tree, mirror symmetry, controller parameters, development.

Pure Python and numpy: nothing here knows about MuJoCo, the database or Ray, so every
other package can depend on it and it can be tested in milliseconds.
"""

from robot.body import DEFAULT_MAX_SIZE, Body, PlacedModule, body_size, develop, mirror_module
from robot.errors import GenomeError
from robot.genome import (
    Brick,
    Core,
    Genome,
    Hinge,
    Module,
    Node,
    hinges,
    parameters,
    walk,
    with_parameters,
)
from robot.operators import MutationSettings, RandomGenomeSettings, mutate, random_genome
from robot.serialization import FORMAT, dumps, from_dict, loads, to_dict
from robot.tree import LabelledTree, labelled_tree

__all__ = [
    "DEFAULT_MAX_SIZE",
    "FORMAT",
    "Body",
    "Brick",
    "Core",
    "Genome",
    "GenomeError",
    "Hinge",
    "LabelledTree",
    "Module",
    "MutationSettings",
    "Node",
    "PlacedModule",
    "RandomGenomeSettings",
    "body_size",
    "develop",
    "dumps",
    "from_dict",
    "hinges",
    "labelled_tree",
    "loads",
    "mirror_module",
    "mutate",
    "parameters",
    "random_genome",
    "to_dict",
    "walk",
    "with_parameters",
]
