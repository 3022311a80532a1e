"""The paper's evolutionary loop as an ask/tell state machine over immutable states.

``Evolution`` holds only the config; ``EvolutionState`` holds the population. ``ask`` gives
the next generation's unevaluated offspring, ``tell`` takes them back evaluated and applies
survivor selection. Nothing here knows about Ray or the database, so the coordinator can
rebuild a state from stored rows and carry on exactly where a killed run stopped.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from robofarm import robot
from robofarm.coordinator import selection
from robofarm.coordinator.config import RunConfig
from robofarm.coordinator.seeds import Purpose, generator, learning_seed


@dataclass(frozen=True, slots=True)
class Individual:
    """One robot. ``fitness`` is None until its evaluation is told back."""

    robot_id: int
    parent_id: int | None
    generation: int
    genome: robot.Genome
    fitness: float | None = None
    learned_params: tuple[float, ...] | None = None

    def evaluated(self, fitness: float, learned_params: Sequence[float]) -> Individual:
        return replace(self, fitness=float(fitness), learned_params=tuple(learned_params))


@dataclass(frozen=True, slots=True)
class GenerationSummary:
    best: float
    mean: float
    std: float
    best_so_far: float
    evaluations: int


@dataclass(frozen=True, slots=True)
class EvolutionState:
    """A completed generation: its population ranked best first, and the run's counters."""

    generation: int
    population: tuple[Individual, ...]
    best_so_far: float
    evaluations: int

    def summary(self) -> GenerationSummary:
        values = np.array([_fitness(i) for i in self.population])
        return GenerationSummary(
            best=float(values.max()),
            mean=float(values.mean()),
            std=float(values.std()),
            best_so_far=self.best_so_far,
            evaluations=self.evaluations,
        )


def _fitness(individual: Individual) -> float:
    if individual.fitness is None:
        raise ValueError(f"robot {individual.robot_id}: has not been evaluated")
    return individual.fitness


class Evolution:
    def __init__(self, *, config: RunConfig) -> None:
        self.config = config
        self.random_settings = robot.RandomGenomeSettings(
            min_size=config.min_initial_size, max_size=config.max_size - 1
        )
        m = config.mutation
        self.mutation_settings = robot.MutationSettings(
            sigma=m.sigma,
            p_add=m.p_add,
            p_remove=m.p_remove,
            p_toggle_phase=m.p_toggle_phase,
            max_changed=m.max_changed,
            max_size=robot.add_size_limit(config.max_size),
        )

    def robot_id(self, generation: int, index: int) -> int:
        """Ids follow birth order: the initial population, then each generation's offspring."""
        if generation == 0:
            return index
        return self.config.population_size + (generation - 1) * self.config.offspring_size + index

    def learning_seed(self, generation: int, index: int) -> int:
        return learning_seed(self.config.seed, generation, index)

    def initial_population(self) -> tuple[Individual, ...]:
        seed = self.config.seed
        return tuple(
            Individual(
                robot_id=self.robot_id(0, i),
                parent_id=None,
                generation=0,
                genome=robot.random_genome(
                    generator(seed, Purpose.INITIAL_GENOME, 0, i), self.random_settings
                ),
            )
            for i in range(self.config.population_size)
        )

    def start(self, evaluated: Sequence[Individual]) -> EvolutionState:
        """Generation 0 complete: rank the evaluated initial population."""
        if len(evaluated) != self.config.population_size:
            raise ValueError(
                f"evaluated: expected {self.config.population_size} robots, got {len(evaluated)}"
            )
        ordered = sorted(evaluated, key=lambda i: (-_fitness(i), i.robot_id))
        return EvolutionState(
            generation=0,
            population=tuple(ordered),
            best_so_far=_fitness(ordered[0]),
            evaluations=self.config.evaluations_after(0),
        )

    def done(self, state: EvolutionState) -> bool:
        return state.generation >= self.config.last_generation

    def ask(self, state: EvolutionState) -> tuple[Individual, ...]:
        """The next generation's offspring: tournament, then mutation, each from its own seed."""
        fitness = [_fitness(i) for i in state.population]
        return tuple(
            self.child(state, index, fitness) for index in range(self.config.offspring_size)
        )

    def contestants(self, generation: int, index: int, population: int) -> tuple[int, ...]:
        """The draw of the tournament that picks the parent of offspring ``index`` of
        ``generation``: indices into the ``population`` robots it is bred from, ranked
        best first. It does not depend on their fitness."""
        rng = generator(self.config.seed, Purpose.TOURNAMENT, generation, index)
        return selection.contestants(population, self.config.tournament_size, rng)

    def parent_rank(self, state: EvolutionState, index: int, fitness: Sequence[float]) -> int:
        """Where in ``state``'s ranked population the parent of offspring ``index`` of the
        next generation is: the winner of that child's own tournament (``fitness`` is the
        population's, in its order)."""
        if not fitness:
            raise ValueError("fitness: cannot select from an empty population")
        drawn = self.contestants(state.generation + 1, index, len(fitness))
        return selection.winner(fitness, drawn)

    def child(self, state: EvolutionState, index: int, fitness: Sequence[float]) -> Individual:
        """Offspring ``index`` of the next generation, alone: the same robot ``ask`` makes,
        whatever else is asked (each child has its own seeds)."""
        generation = state.generation + 1
        parent = state.population[self.parent_rank(state, index, fitness)]
        genome = parent.genome
        if self.config.inheritance == "lamarckian" and parent.learned_params:
            genome = robot.with_parameters(genome, parent.learned_params)
        mutation = generator(self.config.seed, Purpose.MUTATION, generation, index)
        return Individual(
            robot_id=self.robot_id(generation, index),
            parent_id=parent.robot_id,
            generation=generation,
            genome=robot.mutate(genome, mutation, self.mutation_settings),
        )

    def tell(self, state: EvolutionState, offspring: Sequence[Individual]) -> EvolutionState:
        """Survivor selection over the evaluated offspring of generation ``state.generation+1``."""
        if len(offspring) != self.config.offspring_size:
            raise ValueError(
                f"offspring: expected {self.config.offspring_size} robots, got {len(offspring)}"
            )
        children = sorted(offspring, key=lambda i: i.robot_id)
        child_fitness = [_fitness(i) for i in children]
        size = self.config.population_size
        if self.config.survivor_selection == "elitist":
            chosen = selection.elitist([_fitness(i) for i in state.population], child_fitness, size)
        else:
            chosen = selection.generational(child_fitness, size)
        population = tuple(
            children[i] if is_child else state.population[i] for is_child, i in chosen
        )
        generation = state.generation + 1
        return EvolutionState(
            generation=generation,
            population=population,
            best_so_far=max(state.best_so_far, max(child_fitness)),
            evaluations=self.config.evaluations_after(generation),
        )
