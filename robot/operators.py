"""Random genomes and mutation, every choice drawn from a caller's ``numpy.random.Generator``.

Both operators only ever return genomes that develop (no two modules in a cell, within the
size cap): a candidate that would not is redrawn from the same generator, so the outcome is
still a pure function of the generator's state.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from robot.body import DEFAULT_MAX_SIZE, body_size, develop
from robot.errors import GenomeError
from robot.genome import (
    ROTATIONS,
    Brick,
    Core,
    Genome,
    Hinge,
    MirrorPhase,
    Module,
    Path,
    children,
    get_node,
    hinges,
    set_node,
    walk,
)


@dataclass(frozen=True, slots=True, kw_only=True)
class RandomGenomeSettings:
    """The paper's initial population: 15 to 20 modules, half bricks, half hinges."""

    min_size: int = 15
    max_size: int = DEFAULT_MAX_SIZE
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
    """The paper's mutation: parameter noise, then one body operator."""

    sigma: float = 0.1
    p_add: float = 0.45
    p_remove: float = 0.45
    p_toggle_phase: float = 0.10
    max_changed: int = 3
    max_size: int = DEFAULT_MAX_SIZE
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
    rotation = int(ROTATIONS[int(rng.integers(len(ROTATIONS)))])
    if rng.random() < hinge_probability:
        amplitude, phase = rng.random(2)
        return Hinge(rotation=rotation, amplitude=float(amplitude), phase=float(phase))
    return Brick(rotation=rotation)


def _develops(genome: Genome, max_size: int) -> bool:
    try:
        develop(genome, max_size=max_size)
    except GenomeError:
        return False
    return True


def random_genome(rng: np.random.Generator, settings: RandomGenomeSettings | None = None) -> Genome:
    """Grow a robot module by module in random free slots up to a random target size."""
    settings = settings or RandomGenomeSettings()
    target = int(rng.integers(settings.min_size, settings.max_size + 1))
    genome = Genome(mirror_phase="same" if rng.random() < 0.5 else "opposite")
    while body_size(genome) < target:
        free = [
            (path, slot)
            for path, node in walk(genome)
            for slot in node.slots
            if getattr(node, slot) is None
        ]
        placed = False
        for choice in rng.permutation(len(free)):
            path, slot = free[int(choice)]
            new = _new_module(rng, settings.hinge_probability)
            candidate = set_node(genome, (*path, slot), new)
            if body_size(candidate) <= target and _develops(candidate, target):
                genome, placed = candidate, True
                break
        if not placed:
            break
    return genome


def mutate(
    genome: Genome, rng: np.random.Generator, settings: MutationSettings | None = None
) -> Genome:
    """Gaussian noise on every parameter, then one body operator (redrawn until it develops).

    If no draw develops within ``max_tries`` the body is left as it was (parameters still
    mutated): a parent that is itself valid makes this practically unreachable, and it keeps
    a pathological genome from stalling a generation.
    """
    settings = settings or MutationSettings()
    genome = _perturb_parameters(genome, rng, settings.sigma)
    ops = ("add", "remove", "toggle")
    probs = np.array([settings.p_add, settings.p_remove, settings.p_toggle_phase])
    probs = probs / probs.sum()
    for _ in range(settings.max_tries):
        op = ops[int(rng.choice(3, p=probs))]
        candidate: Genome | None
        if op == "toggle":
            flipped: MirrorPhase = "opposite" if genome.mirror_phase == "same" else "same"
            candidate = replace(genome, mirror_phase=flipped)
        elif op == "add":
            candidate = _add_modules(genome, rng, settings)
        else:
            candidate = _remove_modules(genome, rng, settings)
        if candidate is not None and _develops(candidate, settings.max_size):
            return candidate
    return genome


def _perturb_parameters(genome: Genome, rng: np.random.Generator, sigma: float) -> Genome:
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


def _add_modules(
    genome: Genome, rng: np.random.Generator, settings: MutationSettings
) -> Genome | None:
    """Insert 1..max_changed modules, each at a uniformly chosen node and slot.

    Inserting into an occupied slot hangs the displaced subtree on the new module's front,
    so additions can happen inside the tree, not only at its leaves.
    """
    count = int(rng.integers(1, settings.max_changed + 1))
    out = genome
    for _ in range(count):
        nodes = list(walk(out))
        path, node = nodes[int(rng.integers(len(nodes)))]
        slot = node.slots[int(rng.integers(len(node.slots)))]
        displaced = getattr(node, slot)
        new = replace(_new_module(rng, settings.hinge_probability), front=displaced)
        out = set_node(out, (*path, slot), new)
    return out


def _remove_modules(
    genome: Genome, rng: np.random.Generator, settings: MutationSettings
) -> Genome | None:
    """Remove 1..max_changed non-core modules, re-hanging their children on the parent.

    The removed module's ``front`` child takes its place; other children move to the
    parent's slot of the same name if the parent has one and it is free, else they go with
    the module. Returns None when there is nothing to remove.
    """
    count = int(rng.integers(1, settings.max_changed + 1))
    out = genome
    for _ in range(count):
        nodes = [(path, node) for path, node in walk(out) if path]
        if not nodes:
            return None if out == genome else out
        path, node = nodes[int(rng.integers(len(nodes)))]
        out = _splice_out(out, path, node)
    return out


def _splice_out(genome: Genome, path: Path, node: Core | Module) -> Genome:
    parent_path = path[:-1]
    out = set_node(genome, path, getattr(node, "front", None))
    for child_slot, child in children(node):
        if child_slot == "front":
            continue
        parent = get_node(out, parent_path)
        if parent is None or child_slot not in parent.slots:
            continue
        if getattr(parent, child_slot) is None:
            out = set_node(out, (*parent_path, child_slot), child)
    return out
