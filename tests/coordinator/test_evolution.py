"""The ask/tell loop: selection, accounting, determinism, Lamarckian inheritance."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robofarm import robot
from robofarm.coordinator import selection
from robofarm.coordinator.config import PRESET_OVERRIDES, RunConfig, build_config
from robofarm.coordinator.evolution import Evolution, Individual


def _score(individual: Individual) -> Individual:
    """A cheap stand-in fitness: bigger robots with more hinges score higher."""
    g = individual.genome
    value = robot.body_size(g) + 0.5 * len(robot.hinges(g)) + 0.001 * sum(robot.parameters(g))
    return individual.evaluated(value, robot.parameters(g))


def _run(overrides: dict) -> list:
    return _history(Evolution(config=build_config(preset="quick", overrides=overrides)))


def _history(evo: Evolution) -> list:
    state = evo.start([_score(i) for i in evo.initial_population()])
    history = [state]
    while not evo.done(state):
        state = evo.tell(state, [_score(i) for i in evo.ask(state)])
        history.append(state)
    return history


def test_same_seed_same_history_and_different_seed_differs() -> None:
    a, b = _run({"seed": 3}), _run({"seed": 3})
    c = _run({"seed": 4})
    key = lambda h: [[(i.robot_id, robot.dumps(i.genome)) for i in s.population] for s in h]  # noqa: E731
    assert key(a) == key(b)
    assert key(a) != key(c)


def test_elitist_never_loses_its_best_and_generational_may() -> None:
    elitist = _run({"survivor_selection": "elitist", "generations": 6})
    best = [s.summary().best for s in elitist]
    assert best == sorted(best)
    assert all(s.best_so_far == s.summary().best for s in elitist)
    generational = _run({"survivor_selection": "generational", "generations": 6})
    for prev, cur in itertools.pairwise(generational):
        assert all(i.generation == cur.generation for i in cur.population)  # all offspring
        assert cur.best_so_far >= prev.best_so_far


def test_robot_ids_parents_and_evaluation_accounting() -> None:
    history = _run({"generations": 3})
    config = build_config(preset="quick", overrides={"generations": 3})
    evo = Evolution(config=config)
    assert evo.robot_id(0, 11) == 11 and evo.robot_id(1, 0) == 12 and evo.robot_id(2, 3) == 27
    for state in history:
        assert state.evaluations == (state.generation + 1) * 12 * config.learning_budget
        ranks = [i.fitness for i in state.population]
        assert ranks == sorted(ranks, reverse=True)


def test_offspring_come_from_tournaments_over_the_population() -> None:
    config = build_config(preset="quick", overrides={"tournament_size": 12})
    evo = Evolution(config=config)
    state = evo.start([_score(i) for i in evo.initial_population()])
    parents = [o.parent_id for o in evo.ask(state)]
    ids = {i.robot_id for i in state.population}
    assert set(parents) <= ids
    # A tournament of 12 over 12 robots picks the best most of the time.
    assert parents.count(state.population[0].robot_id) >= 6


def test_lamarckian_offspring_start_from_the_parents_learned_parameters() -> None:
    for inheritance, expect_learned in (("darwinian", False), ("lamarckian", True)):
        config = build_config(
            preset="quick",
            overrides={"inheritance": inheritance, "mutation.sigma": 0.0, "tournament_size": 1},
        )
        evo = Evolution(config=config)
        learned = []
        for i in evo.initial_population():
            pairs = len(robot.hinges(i.genome))
            learned.append(i.evaluated(float(i.robot_id), [0.123] * (2 * pairs)))
        state = evo.start(learned)
        by_id = {i.robot_id: i for i in state.population}
        for child in evo.ask(state):
            parent = by_id[child.parent_id]
            if robot.labelled_tree(child.genome) != robot.labelled_tree(parent.genome):
                continue  # the body changed: parameters no longer line up one to one
            values = set(robot.parameters(child.genome))
            if not values:
                continue
            assert (values == {0.123}) is expect_learned


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(-5, 5), min_size=1, max_size=30),
    st.lists(st.floats(-5, 5), min_size=1, max_size=30),
    st.integers(1, 30),
)
def test_elitist_keeps_the_best_of_both_with_ties_to_parents(
    parents: list[float], offspring: list[float], size: int
) -> None:
    chosen = selection.elitist(parents, offspring, size)
    pool = sorted(parents + offspring, reverse=True)
    got = [offspring[i] if child else parents[i] for child, i in chosen]
    assert got == pool[: len(got)]
    assert len(got) == min(size, len(pool))
    # ties: a parent with the same fitness as an offspring comes first
    for (c1, i1), (c2, i2) in itertools.pairwise(chosen):
        f1 = offspring[i1] if c1 else parents[i1]
        f2 = offspring[i2] if c2 else parents[i2]
        if f1 == f2:
            assert not (c1 and not c2)


def test_tournament_is_a_function_of_the_generator() -> None:
    fitness = [0.1, 0.5, 0.3, 0.5]
    a = [selection.tournament(fitness, 3, np.random.default_rng(s)) for s in range(50)]
    b = [selection.tournament(fitness, 3, np.random.default_rng(s)) for s in range(50)]
    assert a == b and set(a) <= {0, 1, 2, 3}
    for s, winner in enumerate(a):
        drawn = [int(c) for c in np.random.default_rng(s).integers(4, size=3)]
        top = max(fitness[c] for c in drawn)
        assert winner == next(c for c in drawn if fitness[c] == top)  # ties: first drawn
    with pytest.raises(ValueError, match="fitness"):
        selection.tournament([], 3, np.random.default_rng(0))


def test_the_size_fields_map_onto_the_papers_size_rule() -> None:
    evo = Evolution(config=build_config())
    assert (evo.random_settings.min_size, evo.random_settings.max_size) == (15, 19)
    assert evo.mutation_settings.max_size == 21  # the paper keeps size < 20 * 1.1
    with pytest.raises(ValueError, match="min_initial_size must be below max_size"):
        build_config(overrides={"min_initial_size": 20})


def test_a_max_size_above_the_builders_cap_runs() -> None:
    # Genomes may outgrow the builder's 21 modules: their extra modules are not built, and
    # every genome still reads back and develops as the worker does it.
    # New runs are refused such a max_size (coordinator.limits); stored ones still run.
    stored = {**PRESET_OVERRIDES["quick"], "max_size": 25, "min_initial_size": 22}
    history = _history(Evolution(config=RunConfig.model_validate({**stored, "generations": 3})))
    genomes = [i.genome for state in history for i in state.population]
    assert max(robot.genome_size(g) for g in genomes) > robot.MAX_BUILT_MODULES
    bodies = [robot.develop(robot.loads(robot.dumps(g))) for g in genomes]
    assert all(body.size <= robot.MAX_BUILT_MODULES for body in bodies)
    assert any(u.reason == "size cap" for body in bodies for u in body.unbuilt)
