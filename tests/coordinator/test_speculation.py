"""Guesses of the next generation: right whenever the late robots rank below the guessed
parents, safest first, never from a parent still running, never past the last generation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robofarm import robot
from robofarm.coordinator.config import build_config
from robofarm.coordinator.evolution import Evolution, EvolutionState, Individual
from robofarm.coordinator.speculation import RequestFor, Speculator
from robofarm.worker.task import TaskRequest


def _evolution(selection: str, generations: int = 3) -> Evolution:
    config = build_config(
        preset="quick",
        overrides={
            "seed": 11,
            "population_size": 12,
            "offspring_size": 12,
            "tournament_size": 4,
            "generations": generations,
            "survivor_selection": selection,
            "max_evaluations": None,
        },
    )
    return Evolution(config=config)


def _request(evolution: Evolution, generation: int) -> RequestFor:
    def request_for(child: Individual, index: int) -> TaskRequest:
        return TaskRequest(
            robot_id=child.robot_id,
            genome=robot.dumps(child.genome),
            physics="fast",
            duration=1.0,
            learning_budget=2,
            seed=evolution.learning_seed(generation, index),
        )

    return request_for


def _scored(robots: tuple[Individual, ...], values: list[float]) -> list[Individual]:
    return [r.evaluated(v, robot.parameters(r.genome)) for r, v in zip(robots, values, strict=True)]


def _generation_one(
    evolution: Evolution, seed: int
) -> tuple[EvolutionState, tuple[Individual, ...]]:
    """Generation 0 done with random scores, and generation 1 bred from it."""
    rng = np.random.default_rng(seed)
    initial = evolution.initial_population()
    state = evolution.start(_scored(initial, rng.normal(size=len(initial)).tolist()))
    return state, evolution.ask(state)


def _truth(
    evolution: Evolution, before: EvolutionState, scored: list[Individual]
) -> dict[int, TaskRequest]:
    after = evolution.tell(before, scored)
    make = _request(evolution, after.generation + 1)
    return {c.robot_id: make(c, i) for i, c in enumerate(evolution.ask(after))}


@pytest.mark.parametrize("selection", ["elitist", "generational"])
def test_with_every_result_known_the_guesses_are_the_next_generation(selection: str) -> None:
    evolution = _evolution(selection)
    before, robots = _generation_one(evolution, seed=1)
    values = np.random.default_rng(2).normal(size=len(robots)).tolist()
    scored = _scored(robots, values)
    speculator = Speculator(
        evolution=evolution, before=before, robots=robots, request_for=_request(evolution, 2)
    )
    for r in scored:
        assert r.fitness is not None
        speculator.record(r.robot_id, r.fitness, r.learned_params or ())
    guesses = speculator.guesses(100)
    assert {g.robot_id: g for g in guesses} == _truth(evolution, before, scored)
    assert speculator.guesses(5) == []  # each robot is guessed once


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    late=st.lists(st.integers(0, 11), min_size=1, max_size=6, unique=True),
    selection=st.sampled_from(["elitist", "generational"]),
)
def test_a_guess_is_right_whenever_no_late_robot_ranks_above_its_parent(
    seed: int, late: list[int], selection: str
) -> None:
    evolution = _evolution(selection)
    before, robots = _generation_one(evolution, seed)
    values = np.random.default_rng(seed + 1).normal(size=len(robots)).tolist()
    scored = _scored(robots, values)
    speculator = Speculator(
        evolution=evolution, before=before, robots=robots, request_for=_request(evolution, 2)
    )
    late_ids = {robots[i].robot_id for i in late}
    for r in scored:
        if r.robot_id not in late_ids:
            assert r.fitness is not None
            speculator.record(r.robot_id, r.fitness, r.learned_params or ())
    guesses = speculator.guesses(100)
    truth = _truth(evolution, before, scored)
    final = evolution.tell(before, scored).population
    rank_of = {ind.robot_id: n for n, ind in enumerate(final)}
    highest_late = min((rank_of[i] for i in late_ids if i in rank_of), default=math.inf)
    ranks = []
    for guess in guesses:
        parent = _parent_of(evolution, speculator, guess)
        assert parent not in late_ids  # never bred from a robot still running
        ranks.append(speculator_rank(speculator, parent))
        if rank_of.get(parent, math.inf) < highest_late:
            assert guess == truth[guess.robot_id]
    assert ranks == sorted(ranks)  # the safest first


def _parent_of(evolution: Evolution, speculator: Speculator, guess: TaskRequest) -> int:
    state = speculator.provisional()
    fitness = [i.fitness if i.fitness is not None else -math.inf for i in state.population]
    index = guess.robot_id - evolution.robot_id(state.generation + 1, 0)
    return state.population[evolution.parent_rank(state, index, fitness)].robot_id


def speculator_rank(speculator: Speculator, robot_id: int) -> int:
    return [i.robot_id for i in speculator.provisional().population].index(robot_id)


def test_a_late_robot_that_lands_on_top_makes_guesses_wrong() -> None:
    """The check above can fail: the best robot arriving last changes the parents."""
    evolution = _evolution("elitist")
    before, robots = _generation_one(evolution, seed=3)
    values = np.random.default_rng(4).normal(size=len(robots)).tolist()
    values[0] = 100.0  # arrives last and ranks first
    scored = _scored(robots, values)
    speculator = Speculator(
        evolution=evolution, before=before, robots=robots, request_for=_request(evolution, 2)
    )
    for r in scored[1:]:
        assert r.fitness is not None
        speculator.record(r.robot_id, r.fitness, r.learned_params or ())
    truth = _truth(evolution, before, scored)
    guesses = speculator.guesses(100)
    assert guesses and any(g != truth[g.robot_id] for g in guesses)


def test_nothing_is_guessed_after_the_last_generation_or_before_any_result() -> None:
    evolution = _evolution("elitist", generations=1)
    before, robots = _generation_one(evolution, seed=5)
    speculator = Speculator(
        evolution=evolution, before=before, robots=robots, request_for=_request(evolution, 2)
    )
    assert speculator.guesses(4) == []  # no result yet
    for r in _scored(robots, [1.0] * len(robots)):
        speculator.record(r.robot_id, 1.0, ())
    assert speculator.guesses(4) == []  # generation 1 is the last
