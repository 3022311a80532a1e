"""The run presets (``robofarm run --preset``, ``config show``, the API's ``preset``): the
keys each sets over ``RunConfig``'s defaults, which are the paper's.

Kept apart from ``coordinator.config`` so that the command line lists them without
importing pydantic: ``robofarm --help`` answers at once.
"""

from __future__ import annotations

from typing import Any

__all__ = ["PRESET_OVERRIDES"]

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
