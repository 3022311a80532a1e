"""The paper's size rule: a genome's size as the paper's code counts it, and its limits.

The paper measures the genotype, not the built body: the core plus each child subtree times
the number of slots it fills, so the mirrored ``sides`` subtree counts twice
(``body_genotype_direct.py:168-174``). Modules the builder skips (a taken cell, the body
full) still count, so this is a property of the genome; a developed
:class:`robot.body.Body` may hold fewer modules.

One constant of the paper, ``MAX_NUMBER_OF_MODULES = 20`` (``config.py:19``), sets two
limits that both come out at 21: the builder stops once 21 modules are built
(``len(grid) > 20``, ``body_genotype_direct.py:54``) and an add-mutation is kept only while
the size stays below ``20 * 1.1`` (``body_genotype_direct.py:426``).
"""

from __future__ import annotations

import math

from robofarm.robot.genome import Genome, Hinge, Module, children

PAPER_MAX_MODULES = 20
"""The paper's ``MAX_NUMBER_OF_MODULES`` (``config.py:19``)."""

MAX_BUILT_MODULES = PAPER_MAX_MODULES + 1
"""Modules (core included) the builder builds at most: it skips once ``len(grid) > 20``."""

INITIAL_SIZE_RANGE: tuple[int, int] = (15, 19)
"""Target sizes of a random genome, both ends included: ``rng.integers(15, 20)``
(``body_genotype_direct.py:400``, ``config.py:13-14``)."""


def add_size_limit(max_number_of_modules: int) -> int:
    """The largest genome size an add-mutation keeps: the paper keeps ``size < m * 1.1``.

    Computed on the same float product as the paper's comparison, so that a product that
    lands a hair above an integer (``100 * 1.1 == 110.00000000000001``) lets that integer
    through exactly as the paper's code does.
    """
    if max_number_of_modules < 1:
        raise ValueError(f"max_number_of_modules: must be at least 1, got {max_number_of_modules}")
    return math.ceil(max_number_of_modules * 1.1) - 1


GENOME_SIZE_LIMIT = add_size_limit(PAPER_MAX_MODULES)
"""21: the largest genome size the paper's add-mutation keeps."""


def genome_size(genome: Genome) -> int:
    """Modules of the genome, the core included and the ``sides`` subtree twice."""
    core = genome.core
    return 1 + _count(core.front) + _count(core.back) + 2 * _count(core.sides)


def genome_hinge_count(genome: Genome) -> int:
    """Hinges of the genome, those of the ``sides`` subtree twice (``get_amount_hinges``)."""
    core = genome.core
    return _hinges(core.front) + _hinges(core.back) + 2 * _hinges(core.sides)


def _count(node: Module | None) -> int:
    if node is None:
        return 0
    return 1 + sum(_count(child) for _, child in children(node))


def _hinges(node: Module | None) -> int:
    if node is None:
        return 0
    own = 1 if isinstance(node, Hinge) else 0
    return own + sum(_hinges(child) for _, child in children(node))
