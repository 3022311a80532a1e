"""Starting the next generation's robots while this generation's last ones still run.

A generation ends with its slowest robot: 200 robots on 64 CPUs is 3.1 a CPU, and even
in the best order (``coordinator.ordering``) a sixth of the CPUs' time goes idle waiting
for the last few. The next generation cannot be bred until they are back, since survivor
selection needs every fitness. But most of it can be guessed: a child's parent is the
winner of its own tournament of 20 over the population ranked best first, which is the
contestant ranked highest, usually one of the first few. With the robots still running
put last (as if they scored minus infinity), the ranking of the others is already the
final one down to wherever a late robot lands; a child whose parent ranks above that is
the very robot ``ask`` will breed, with the same genome and seeds.

``Speculator`` makes those guesses for the CPUs the tail leaves idle: each time the farm
has a free CPU and nothing of this generation left to send, it is asked for that many
robots of the next generation, safest first (the parent ranked highest; then in breeding
order). Nothing it guesses is recorded: the dispatcher keeps the results aside and hands
one over only for a request that equals, field for field, one the coordinator really
makes for the next generation (``RayDispatcher``); a wrong guess is cancelled or thrown
away and costs only the CPU time it took, which was idle anyway. The database is the
same as without speculation: every result is still a function of its request alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from robofarm.coordinator.evolution import Evolution, EvolutionState, Individual
from robofarm.worker.task import TaskRequest

RequestFor = Callable[[Individual, int], TaskRequest]
"""The task request of a robot of the next generation, by its index in the generation."""


class Speculator:
    """Guesses of generation ``G + 1``'s robots while generation ``G`` is evaluated.

    ``before`` is the state ``G`` was bred from (None for the initial population), and
    ``robots`` are ``G``'s robots; ``record`` each result of ``G`` as it arrives (and
    those recorded before a resume), then ``guesses(n)`` gives up to ``n`` requests not
    guessed before.
    """

    def __init__(
        self,
        *,
        evolution: Evolution,
        before: EvolutionState | None,
        robots: Sequence[Individual],
        request_for: RequestFor,
    ) -> None:
        self._evolution = evolution
        self._before = before
        self._robots = tuple(robots)
        self._request_for = request_for
        self._known: dict[int, tuple[float, tuple[float, ...]]] = {}
        self._guessed: set[int] = set()

    def record(self, robot_id: int, fitness: float, learned_params: Sequence[float]) -> None:
        self._known[robot_id] = (float(fitness), tuple(learned_params))

    @property
    def guessed(self) -> int:
        """How many robots of the next generation have been guessed so far."""
        return len(self._guessed)

    def provisional(self) -> EvolutionState:
        """Generation ``G`` complete as if every robot still running scored minus infinity."""
        scored = []
        for individual in self._robots:
            fitness, params = self._known.get(individual.robot_id, (-math.inf, ()))
            scored.append(individual.evaluated(fitness, params))
        if self._before is None:
            return self._evolution.start(scored)
        return self._evolution.tell(self._before, scored)

    def guesses(self, count: int) -> list[TaskRequest]:
        """Up to ``count`` requests of the next generation, the safest first: those whose
        parent ranks highest, so that a late robot is least likely to land above it."""
        if count <= 0 or not self._known or len(self._guessed) >= self._evolution_size():
            return []
        state = self.provisional()
        if self._evolution.done(state):
            return []
        fitness = [i.fitness if i.fitness is not None else -math.inf for i in state.population]
        ranked = []
        for index in range(self._evolution_size()):
            if index in self._guessed:
                continue
            rank = self._evolution.parent_rank(state, index, fitness)
            if math.isinf(fitness[rank]) and fitness[rank] < 0:
                continue  # its parent is still running: nothing to guess from
            ranked.append((rank, index))
        ranked.sort()
        out = []
        for _, index in ranked[:count]:
            self._guessed.add(index)
            out.append(self._request_for(self._evolution.child(state, index, fitness), index))
        return out

    def _evolution_size(self) -> int:
        return self._evolution.config.offspring_size
