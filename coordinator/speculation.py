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
robots of the next generation, the likeliest right first (``chance``: how many of this
generation's robots back so far beat the guessed parent, against how many are still
out), none below even odds. Nothing it guesses is recorded: the dispatcher keeps the
results aside and hands one over only for a request equal, field for field, to one the
coordinator really makes for the next generation (``RayDispatcher``). A wrong guess is
cancelled or thrown away and costs only the CPU time it took, which was idle anyway.
The database is the same as without speculation: every result is a function of its
request alone.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence

from robofarm.coordinator import selection
from robofarm.coordinator.evolution import Evolution, EvolutionState, Individual
from robofarm.worker.task import TaskRequest

MIN_CHANCE = 0.5
"""Guesses less likely than this to be right are not made: on a farm far larger than a
generation (256 CPUs for 200 robots) the first results would otherwise start dozens of
guesses, nearly all wrong, that hold CPUs another run could use."""


def chance(*, beaten_by: int, known: int, late: int) -> float:
    """How likely a guess is right: that none of the ``late`` robots still running beats
    its parent, when ``beaten_by`` of the ``known`` robots of this generation back so far
    did (a late robot is drawn like them; the rate with one success and one failure
    added, so that a few results never make a guess look certain)."""
    rate = (beaten_by + 1) / (known + 2)
    return float((1.0 - rate) ** late)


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
        self._draws: dict[tuple[int, int], tuple[int, ...]] = {}
        self._exhausted = False
        """The last call found fewer guesses than asked and no result came since: the
        next finds none either (a farm with CPUs to spare asks at every wait)."""

    def record(self, robot_id: int, fitness: float, learned_params: Sequence[float]) -> None:
        self._known[robot_id] = (float(fitness), tuple(learned_params))
        self._exhausted = False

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
        """Up to ``count`` requests of the next generation, the likeliest right first, and
        only those at least ``MIN_CHANCE`` likely (``chance``)."""
        if count <= 0 or self._exhausted or not self._known:
            return []
        state = self.provisional()
        if self._evolution.done(state):
            self._exhausted = True
            return []
        fitness = [i.fitness if i.fitness is not None else -math.inf for i in state.population]
        scores = sorted(f for f, _ in self._known.values())
        late = len(self._robots) - len(self._known)
        ranked = []
        for index in range(self._evolution_size()):
            if index in self._guessed:
                continue
            rank = selection.winner(fitness, self._draw(state.generation + 1, index, len(fitness)))
            if math.isinf(fitness[rank]) and fitness[rank] < 0:
                continue  # its parent is still running: nothing to guess from
            beaten_by = len(scores) - bisect.bisect_right(scores, fitness[rank])
            odds = chance(beaten_by=beaten_by, known=len(scores), late=late)
            if odds >= MIN_CHANCE:
                ranked.append((-odds, rank, index))
        ranked.sort()
        self._exhausted = len(ranked) <= count
        out = []
        for _, _, index in ranked[:count]:
            self._guessed.add(index)
            out.append(self._request_for(self._evolution.child(state, index, fitness), index))
        return out

    def _draw(self, generation: int, index: int, population: int) -> tuple[int, ...]:
        """Child ``index``'s tournament draw, made once: it does not depend on fitness."""
        key = (index, population)
        drawn = self._draws.get(key)
        if drawn is None:
            drawn = self._draws[key] = self._evolution.contestants(generation, index, population)
        return drawn

    def _evolution_size(self) -> int:
        return self._evolution.config.offspring_size
