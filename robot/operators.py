"""Random genomes and mutation as the paper's code makes them, every choice drawn from a
caller's ``numpy.random.Generator``.

Neither operator looks at the grid: as in the paper, a genome may hold modules whose cell is
taken or that come after the builder's cap; they stay in the genome, count for its size and
can be built again once a mutation frees their cell. The only limit is the paper's size
rule (:mod:`robot.size`). The outcome is a pure function of the generator's state.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from robofarm.robot.edits import insert_module, remove_module
from robofarm.robot.genome import (
    ROTATIONS,
    Brick,
    Genome,
    Hinge,
    MirrorPhase,
    Module,
    hinges,
    set_node,
    walk,
)
from robofarm.robot.size import GENOME_SIZE_LIMIT, INITIAL_SIZE_RANGE, genome_size


@dataclass(frozen=True, slots=True, kw_only=True)
class RandomGenomeSettings:
    """The paper's initial genomes: grown to a target size drawn from ``min_size`` to
    ``max_size`` (both included; the paper's ``rng.integers(15, 20)``), half bricks and half
    hinges."""

    min_size: int = INITIAL_SIZE_RANGE[0]
    max_size: int = INITIAL_SIZE_RANGE[1]
    hinge_probability: float = 0.5

    def __post_init__(self) -> None:
        if self.min_size < 1:
            raise ValueError(f"min_size: must be at least 1, got {self.min_size}")
        if self.max_size < self.min_size:
            raise ValueError(
                f"max_size: must be at least min_size ({self.min_size}), got {self.max_size}"
            )
        if not 0.0 <= self.hinge_probability <= 1.0:
            raise ValueError(f"hinge_probability: must lie in [0, 1], got {self.hinge_probability}")


@dataclass(frozen=True, slots=True, kw_only=True)
class MutationSettings:
    """The paper's mutation: parameter noise, then one body operator.

    ``max_size`` is the size rule of the add operator: additions that leave the genome
    larger are drawn again (21, the paper's ``size < 20 * 1.1``). Removal and the phase
    toggle are always kept, as in the paper.
    """

    sigma: float = 0.1
    p_add: float = 0.45
    p_remove: float = 0.45
    p_toggle_phase: float = 0.10
    max_changed: int = 3
    max_size: int = GENOME_SIZE_LIMIT
    hinge_probability: float = 0.5
    max_tries: int = 200

    def __post_init__(self) -> None:
        if self.sigma < 0.0:
            raise ValueError(f"sigma: must be >= 0, got {self.sigma}")
        probs = (self.p_add, self.p_remove, self.p_toggle_phase)
        if any(p < 0.0 for p in probs) or not np.isclose(sum(probs), 1.0):
            raise ValueError(
                f"p_add, p_remove, p_toggle_phase: must be >= 0 and sum to 1, got {probs}"
            )
        if self.max_changed < 1:
            raise ValueError(f"max_changed: must be at least 1, got {self.max_changed}")
        if self.max_size < 1:
            raise ValueError(f"max_size: must be at least 1, got {self.max_size}")
        if not 0.0 <= self.hinge_probability <= 1.0:
            raise ValueError(f"hinge_probability: must lie in [0, 1], got {self.hinge_probability}")
        if self.max_tries < 1:
            raise ValueError(f"max_tries: must be at least 1, got {self.max_tries}")


def _new_module(rng: np.random.Generator, hinge_probability: float) -> Module:
    """A module of the paper's ``choose_random_module``: any rotation; a hinge gets a new
    (amplitude, phase) pair drawn from U(0, 1) (``brain_genotype_simple.py:50-53``)."""
    rotation = int(ROTATIONS[int(rng.integers(len(ROTATIONS)))])
    if rng.random() < hinge_probability:
        amplitude, phase = rng.random(2)
        return Hinge(rotation=rotation, amplitude=float(amplitude), phase=float(phase))
    return Brick(rotation=rotation)


def random_genome(rng: np.random.Generator, settings: RandomGenomeSettings | None = None) -> Genome:
    """Grow a genome module by module, each in a uniformly chosen free slot of the tree,
    until its size reaches a random target, then draw the phase flag.

    As in the paper (``body_genotype_direct.py:399-411``) the sides subtree's free slots
    count once, a module lands in its slot whatever cell it would fill, and one added last
    in ``sides`` counts twice, so the size can end one above the target.
    """
    settings = settings or RandomGenomeSettings()
    target = int(rng.integers(settings.min_size, settings.max_size + 1))
    genome = Genome()
    while genome_size(genome) < target:
        free = [
            (*path, slot)
            for path, node in walk(genome)
            for slot in node.slots
            if getattr(node, slot) is None
        ]
        where = free[int(rng.integers(len(free)))]
        genome = set_node(genome, where, _new_module(rng, settings.hinge_probability))
    flag: MirrorPhase = "same" if rng.random() < 0.5 else "opposite"
    return replace(genome, mirror_phase=flag)


def mutate(
    genome: Genome, rng: np.random.Generator, settings: MutationSettings | None = None
) -> Genome:
    """Gaussian noise on every parameter, then one body operator, as the paper's code.

    The operator is drawn again (with a fresh copy of the body) while an addition breaks the
    size rule (``body_genotype_direct.py:413-452``). A genome already above the limit can
    then only lose modules or toggle its flag; if ``max_tries`` draws all break the rule
    (only possible with ``p_add`` near 1), the body is left as it was, parameters still
    mutated, so that a pathological setting cannot stall a generation.
    """
    settings = settings or MutationSettings()
    genome = _perturb_parameters(genome, rng, settings.sigma)
    total = settings.p_add + settings.p_remove + settings.p_toggle_phase
    add_below = settings.p_add / total
    remove_below = (settings.p_add + settings.p_remove) / total
    for _ in range(settings.max_tries):
        chooser = rng.random()
        if chooser < add_below:
            candidate = _add_modules(genome, rng, settings)
            if genome_size(candidate) <= settings.max_size:
                return candidate
        elif chooser < remove_below:
            return _remove_modules(genome, rng, settings)
        else:
            flipped: MirrorPhase = "opposite" if genome.mirror_phase == "same" else "same"
            return replace(genome, mirror_phase=flipped)
    return genome


def _perturb_parameters(genome: Genome, rng: np.random.Generator, sigma: float) -> Genome:
    """Noise on every hinge's pair, built or not, clipped to [0, 1] (``mutate_brain``)."""
    found = hinges(genome)
    if not found or sigma == 0.0:
        return genome
    noise = rng.normal(0.0, sigma, size=(len(found), 2))
    out = genome
    for (path, hinge), (da, dp) in zip(found, noise, strict=True):
        new = replace(
            hinge,
            amplitude=float(np.clip(hinge.amplitude + da, 0.0, 1.0)),
            phase=float(np.clip(hinge.phase + dp, 0.0, 1.0)),
        )
        out = set_node(out, path, new)
    return out


def _add_modules(genome: Genome, rng: np.random.Generator, settings: MutationSettings) -> Genome:
    """Insert 1..max_changed modules, each at a uniformly chosen node (the core included)
    and a uniformly chosen slot of it, free or not (:func:`robot.edits.insert_module`)."""
    count = int(rng.integers(1, settings.max_changed + 1))
    out = genome
    for _ in range(count):
        nodes = list(walk(out))
        path, node = nodes[int(rng.integers(len(nodes)))]
        slot = node.slots[int(rng.integers(len(node.slots)))]
        out = insert_module(out, path, slot, _new_module(rng, settings.hinge_probability))
    return out


def _remove_modules(genome: Genome, rng: np.random.Generator, settings: MutationSettings) -> Genome:
    """Remove 1..max_changed uniformly chosen non-core modules, one after the other
    (:func:`robot.edits.remove_module`); a genome that runs out of modules stops early."""
    count = int(rng.integers(1, settings.max_changed + 1))
    out = genome
    for _ in range(count):
        paths = [path for path, _ in walk(out) if path]
        if not paths:
            break
        out = remove_module(out, paths[int(rng.integers(len(paths)))])
    return out
