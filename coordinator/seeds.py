"""Every random stream of a run, derived from its seed by what it is for, never by order.

Each offspring's tournament, mutation and learning get their own ``SeedSequence`` keyed by
(purpose, generation, index), so results do not depend on how many workers there are, in
which order results return, or whether the run was resumed in between.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Purpose(IntEnum):
    INITIAL_GENOME = 0
    TOURNAMENT = 1
    MUTATION = 2
    LEARNING = 3
    JOB_LEARNING = 4
    JOB_DRAW = 5


def seed_sequence(
    run_seed: int, purpose: Purpose, generation: int, index: int
) -> np.random.SeedSequence:
    return np.random.SeedSequence(entropy=run_seed, spawn_key=(int(purpose), generation, index))


def generator(run_seed: int, purpose: Purpose, generation: int, index: int) -> np.random.Generator:
    return np.random.default_rng(seed_sequence(run_seed, purpose, generation, index))


def learning_seed(run_seed: int, generation: int, index: int) -> int:
    """A plain integer for the worker's learner: JSON-safe across Ray and the database."""
    words = seed_sequence(run_seed, Purpose.LEARNING, generation, index).generate_state(2)
    return int(words[0]) << 32 | int(words[1])


def job_learning_seed(job_seed: int, index: int) -> int:
    """A job task's learning seed, from the job's seed and the task's place in the job
    (never an id or the order results come back), so a job made again, or resumed, learns
    the same samples. 63 bits, so that it fits the signed ``job_tasks.seed`` column."""
    sequence = np.random.SeedSequence(
        entropy=job_seed, spawn_key=(int(Purpose.JOB_LEARNING), index)
    )
    words = sequence.generate_state(2)
    return (int(words[0]) >> 1) << 32 | int(words[1])


def job_task_generator(job_seed: int, index: int) -> np.random.Generator:
    """What a job draws for its task ``index`` when it is planned (a budget study's random
    genome, or its random first sample): apart from the task's learning seed, and from the
    job's seed and the task's place only, so the same job planned again draws the same."""
    sequence = np.random.SeedSequence(entropy=job_seed, spawn_key=(int(Purpose.JOB_DRAW), index))
    return np.random.default_rng(sequence)
