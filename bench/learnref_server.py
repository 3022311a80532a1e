"""bayes_opt 1.4.3 set up as the paper's learner, answering over a JSON-lines pipe.

``robofarm.bench.learnref`` starts this file by its path with the reference venv's Python
(the one ``/work/shared/reference/setup`` builds: bayes_opt 1.4.3, scikit-learn 1.5.2),
so it imports nothing of robofarm, not even the ``robofarm.bench`` package it sits in.
robofarm simulates every sample itself and only asks this process where to sample next,
so a comparison differs in the optimiser alone.

The configuration is the paper's (``evolve_and_learn/main.py:196-245``, ``config.py``):
``BayesianOptimization(f=None, allow_duplicate_points=True, random_state=<int>)`` over
[0, 1] per parameter, ``set_gp_params(alpha=1e-100, kernel=Matern(nu=2.5,
length_scale=0.2, length_scale_bounds=(0.2 - 0.01, 0.2 + 0.01)))``, UCB with kappa 3,
``optimizer.suggest(utility)``, then 10,000 Gaussian steps (sigma 0.001, not clipped)
around the best sample so far (``>=``: the latest of equal fitnesses), keeping the step
of the highest UCB if it beats the suggestion's.  Two liberties, neither changing what
is computed: the paper evaluates its steps one ``utility`` call at a time, here all
10,000 go through one call (the same GP prediction per row, up to rounding); and the
paper draws them from numpy's unseeded global generator, here from a ``RandomState``
seeded by the client (the same legacy Gaussian stream: an array draw yields the scalar
draws in row order).
Parameters are named ``p0000, p0001, ...`` so bayes_opt's sorted key order is the order
of robofarm's parameter vector.

Protocol, one JSON object per line each way::

    -> {"start": {"dims": d, "random_state": r, "numpy_seed": s}}   <- {"started": d}
    -> {"tell": {"params": [...], "fitness": f}}    <- {"suggest": [...], "seconds": t}
    -> {"stop": true}                                (or end of input)

``tell`` registers a sample and answers the next suggestion (``seconds`` is the time
bayes_opt took).  A bad message gets ``{"error": "..."}`` and the process exits 1.
bayes_opt prints (e.g. on a duplicate point), so the protocol uses the original standard
output and ``sys.stdout`` is pointed at standard error.
"""

from __future__ import annotations

import json
import sys
import time
import warnings
from typing import Any, TextIO

import numpy as np

KAPPA = 3.0
ALPHA = 1e-100
NU = 2.5
LENGTH_SCALE = 0.2
NEIGHBOUR_SCALE = 0.001
NEIGHBOUR_STEPS = 10_000


class PaperLearner:
    """One robot's learning state, as the paper's ``learn`` function keeps it."""

    def __init__(self, *, dims: int, random_state: int, numpy_seed: int) -> None:
        from bayes_opt import BayesianOptimization, UtilityFunction
        from sklearn.gaussian_process.kernels import Matern

        self.keys = [f"p{index:04d}" for index in range(dims)]
        self.optimizer: Any = BayesianOptimization(
            f=None,
            pbounds={key: [0, 1] for key in self.keys},
            allow_duplicate_points=True,
            random_state=random_state,
        )
        self.optimizer.set_gp_params(
            alpha=ALPHA,
            kernel=Matern(
                nu=NU,
                length_scale=LENGTH_SCALE,
                length_scale_bounds=(LENGTH_SCALE - 0.01, LENGTH_SCALE + 0.01),
            ),
        )
        self.utility: Any = UtilityFunction(kind="ucb", kappa=KAPPA)
        self.steps = np.random.RandomState(numpy_seed)
        self.best_fitness: float | None = None
        self.best_point = np.zeros(dims)

    def tell(self, params: list[float], fitness: float) -> None:
        if self.best_fitness is None or fitness >= self.best_fitness:
            self.best_fitness = fitness
            self.best_point = np.array(params, dtype=np.float64)
        self.optimizer.register(params=dict(zip(self.keys, params, strict=True)), target=fitness)

    def suggest(self) -> list[float]:
        suggestion = self.optimizer.suggest(self.utility)
        point = np.array([suggestion[key] for key in self.keys], dtype=np.float64)
        gp = self.optimizer._gp
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            incumbent = float(np.ravel(self.utility.utility([point], gp, 0))[0])
            steps = self.best_point + self.steps.normal(
                0.0, NEIGHBOUR_SCALE, size=(NEIGHBOUR_STEPS, len(self.keys))
            )
            values = np.ravel(self.utility.utility(steps, gp, 0))
        best = int(np.argmax(values))
        if float(values[best]) > incumbent:
            point = steps[best]
        return [float(value) for value in point]


def _reply(out: TextIO, message: dict[str, object]) -> None:
    out.write(json.dumps(message) + "\n")
    out.flush()


def serve(stdin: TextIO, out: TextIO) -> int:
    learner: PaperLearner | None = None
    for line in stdin:
        message = json.loads(line)
        if "start" in message:
            start = message["start"]
            learner = PaperLearner(
                dims=int(start["dims"]),
                random_state=int(start["random_state"]),
                numpy_seed=int(start["numpy_seed"]),
            )
            _reply(out, {"started": len(learner.keys)})
        elif "tell" in message and learner is not None:
            tell = message["tell"]
            began = time.perf_counter()
            learner.tell([float(value) for value in tell["params"]], float(tell["fitness"]))
            suggestion = learner.suggest()
            _reply(out, {"suggest": suggestion, "seconds": time.perf_counter() - began})
        elif "stop" in message:
            return 0
        else:
            _reply(out, {"error": f"unexpected message (start first): {line.strip()[:200]}"})
            return 1
    return 0


if __name__ == "__main__":
    protocol = sys.stdout
    sys.stdout = sys.stderr
    sys.exit(serve(sys.stdin, protocol))
