"""What a robot is: genome tree, mirror symmetry, controller parameters, development.

Pure Python and numpy: nothing here knows about MuJoCo, the database or Ray, so every
other package can depend on it and it can be tested in milliseconds.
"""

from robofarm.robot.body import (
    Body,
    PlacedModule,
    UnbuiltModule,
    UnbuiltReason,
    body_size,
    describe_unbuilt,
    develop,
    mirror_module,
)
from robofarm.robot.edits import insert_module, remove_module
from robofarm.robot.errors import GenomeError
from robofarm.robot.genome import (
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
from robofarm.robot.operators import MutationSettings, RandomGenomeSettings, mutate, random_genome
from robofarm.robot.serialization import FORMAT, dumps, from_dict, loads, to_dict
from robofarm.robot.size import (
    GENOME_SIZE_LIMIT,
    INITIAL_SIZE_RANGE,
    MAX_BUILT_MODULES,
    PAPER_MAX_MODULES,
    add_size_limit,
    genome_hinge_count,
    genome_size,
)
from robofarm.robot.tree import LabelledTree, labelled_tree

__all__ = [
    "FORMAT",
    "GENOME_SIZE_LIMIT",
    "INITIAL_SIZE_RANGE",
    "MAX_BUILT_MODULES",
    "PAPER_MAX_MODULES",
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
    "UnbuiltModule",
    "UnbuiltReason",
    "add_size_limit",
    "body_size",
    "describe_unbuilt",
    "develop",
    "dumps",
    "from_dict",
    "genome_hinge_count",
    "genome_size",
    "hinges",
    "insert_module",
    "labelled_tree",
    "loads",
    "mirror_module",
    "mutate",
    "parameters",
    "random_genome",
    "remove_module",
    "to_dict",
    "walk",
    "with_parameters",
]
