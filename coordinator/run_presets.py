"""The run presets (``robofarm run --preset``, ``config show``, the API's ``preset``): the
keys each sets over ``RunConfig``'s defaults, which are the paper's; and what the
``generations`` key counts, said in the help as in the config.

Kept apart from ``coordinator.config`` so that the command line lists them without
importing pydantic: ``robofarm --help`` answers at once.
"""

from __future__ import annotations

from typing import Any, Final

__all__ = ["GENERATIONS_MEANING", "PRESET_OVERRIDES"]

PRESET_OVERRIDES: dict[str, dict[str, Any]] = {
    "paper": {},
    "quick": {
        "population_size": 12,
        "offspring_size": 12,
        "tournament_size": 4,
        "learning_budget": 5,
        "max_evaluations": None,
        "generations": 4,
        "physics": "fast",
        "duration": 8.0,
    },
}

GENERATIONS_MEANING: Final = (
    "generations evolved after the initial population, which is generation 0: "
    "generations=N evaluates generations 0 to N, N + 1 populations in all "
    "(generations=2: 0, 1 and 2)"
)
"""What ``generations`` counts, said in the same words wherever it is shown (the config's
description, ``robofarm run --help``, the API schema), since a count that leaves the initial
population out is easy to read as one that includes it."""
