"""What several benchmarks share: the robot they time, and the reference's input checks.

``bench_robot`` is here, not in ``sim``, because ``bench coordinator`` times the worker on
the same robot as ``bench sim`` (so their figures agree) and neither should import the
other. ``reference_inputs`` checks ``bench model``'s and ``bench paper``'s input before
minutes of simulation, with the messages the command line has always given.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from robofarm import robot

__all__ = ["bench_robot", "reference_inputs"]


def bench_robot(*, size: int = 20, min_hinges: int = 6, seed: int = 0) -> robot.Genome:
    """The first random genome (from ``seed`` on) of exactly ``size`` modules, enough hinges."""
    for s in range(seed, seed + 10_000):
        genome = robot.random_genome(np.random.default_rng(s))
        body = robot.develop(genome)
        if body.size == size and body.hinge_count >= min_hinges:
            return genome
    raise ValueError(f"size: no random genome of {size} modules with {min_hinges} hinges found")


def _check_genome(path: str) -> None:
    """Read and parse one genome file; a ValueError naming the file as given if either fails."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as error:
        raise ValueError(f"{path}: cannot read ({error.strerror})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a UTF-8 text file") from None
    try:
        robot.loads(text)
    except robot.GenomeError as error:
        raise ValueError(f"{path}: {error}") from None


def reference_inputs(which: str, reference: str, genomes: Sequence[str]) -> tuple[Path, list[Path]]:
    """The paper reference's directory and the genome files, checked for ``bench which``.

    ``which`` is ``model`` (needs the reference's ``paper-model``) or ``paper`` (its
    ``paper-eval``); at least 3 genomes are needed for a rank correlation. Bad input is a
    ValueError (exit 2 on the command line) before anything is simulated.
    """
    root = Path(reference)
    tool = root / ("paper-model" if which == "model" else "paper-eval")
    if not tool.exists():
        raise ValueError(f"--reference: {root} has no {tool.name} (the paper reference)")
    if len(genomes) < 3:
        raise ValueError(f"--genomes: {which} needs at least 3 genome files")
    for path in genomes:
        _check_genome(path)
    return root, [Path(p) for p in genomes]
