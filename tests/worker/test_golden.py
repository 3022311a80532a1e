"""A physics change is never silent: generation 0 of the README's quick run gives, bit for
bit, the fitness values stored in ``golden_quick.json`` under the locked stack. A lock
refresh or a code change that moves them fails here until the values are stored again
(``.venv/bin/python -m tests.worker.golden --write``), which a reviewer then sees."""

from __future__ import annotations

import json

import pytest

from tests.worker.golden import GOLDEN, compute

pytestmark = pytest.mark.slow


def test_generation_zero_of_the_quick_run_is_the_stored_one() -> None:
    stored = json.loads(GOLDEN.read_text(encoding="utf-8"))
    now = compute()
    assert now["stack"] == stored["stack"], (
        "the physics stack changed (stored -> now); if that is meant, store the new values "
        "with `.venv/bin/python -m tests.worker.golden --write`"
    )
    assert now["fitness"] == stored["fitness"]
