"""Reference suggestions of ``worker.learning``, recorded once from a known implementation.

``tests/worker/test_learning_reference.py`` runs the learner again on the same objectives
and seeds and checks every sample against these to 1e-9, so that a faster path through
the GP fit or the acquisition cannot change what the robots are given.  The stored values
were computed by the learner of commit 49a5135 (before the fit was memoised and the
random batches screened), with the paper's default settings (10,000 warm-up points and
steps, 10 starts, 5 restarts of the fit).  Re-record them only for a change of the
search that is meant, with::

    .venv/bin/python -m tests.worker.learning_reference --write [--long]

``--long`` adds the 500-sample case (about 15 minutes with the old path).
"""

from __future__ import annotations

import argparse
import json
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from robofarm.bench.learn import benchmark_objective
from robofarm.worker.learning import LearningSettings, learn

REFERENCE = Path(__file__).with_name("learning_reference.json")
LONG_REFERENCE = Path(__file__).with_name("learning_reference_500.json")


def plateau(x: np.ndarray) -> float:
    """Zero over most of the cube (robots that do not move), a bump near (0.7, ..., 0.7)."""
    return float(max(0.0, 1.0 - 8.0 * np.mean((x - 0.7) ** 2)))


OBJECTIVES: dict[str, Callable[[np.ndarray], float]] = {
    "benchmark": benchmark_objective,
    "plateau": plateau,
}

# (objective, dimensions, samples, seed): 20 parameters as the bench robot, 2 where the
# samples soon cover the square, and a plateau of equal fitnesses.
CASES: tuple[tuple[str, int, int, int], ...] = (
    ("benchmark", 20, 60, 0),
    ("benchmark", 2, 60, 1),
    ("plateau", 6, 60, 2),
)
LONG_CASE: tuple[str, int, int, int] = ("benchmark", 20, 500, 0)


def run_case(name: str, dims: int, budget: int, seed: int) -> list[list[float]]:
    """Every sample's parameters of one learning run, x0 first."""
    x0 = np.random.default_rng(1000 + seed).random(dims)
    result = learn(OBJECTIVES[name], x0, settings=LearningSettings(budget=budget), seed=seed)
    return [list(sample.params) for sample in result.samples]


def record(cases: tuple[tuple[str, int, int, int], ...]) -> dict[str, Any]:
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
    ).stdout.strip()
    return {
        "what": "every sample of worker.learning.learn, default settings, x0 from "
        "default_rng(1000 + seed)",
        "commit": commit,
        "cases": [
            {"objective": n, "dims": d, "budget": b, "seed": s, "samples": run_case(n, d, b, s)}
            for n, d, b, s in cases
        ],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--write", action="store_true", help="store the reference values")
    parser.add_argument("--long", action="store_true", help="the 500-sample case too")
    args = parser.parse_args()
    if not args.write:
        parser.error("nothing to do without --write")
    REFERENCE.write_text(json.dumps(record(CASES), indent=1) + "\n")
    if args.long:
        LONG_REFERENCE.write_text(json.dumps(record((LONG_CASE,))) + "\n")


if __name__ == "__main__":
    main()
