"""Real tiny studies for the analysis tests: TINY runs driven by the real coordinator.

``study_url`` is 2 conditions x 2 seeds on SQLite, built once per session and only read;
``unfinished_url`` is a copy with one more run of the first condition that a crash left
``running`` after two generations, and one queued run with no generation at all.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from robofarm import db
from robofarm.analysis import RunData
from robofarm.coordinator.config import build_config
from robofarm.coordinator.runner import Coordinator
from robofarm.runs import serve_runs
from tests.conftest import TINY, Crash, CrashingDispatcher

CONDITIONS: tuple[dict[str, Any], ...] = (
    {"survivor_selection": "elitist", "learning_budget": 1},
    {"survivor_selection": "generational", "learning_budget": 2},
)
"""Two conditions differing in two keys, at different evaluations per generation."""
SEEDS = (1, 2)
LABELS = (
    "survivor_selection=elitist, learning_budget=1",
    "survivor_selection=generational, learning_budget=2",
)


def sessions_for(url: str) -> tuple[db.SessionFactory, Any]:
    engine = db.make_engine(url)
    db.migrate(engine)
    return db.session_factory(engine), engine


def create_run(sessions: db.SessionFactory, *, seed: int, **overrides: Any) -> int:
    config = build_config(preset="quick", overrides={**TINY, **overrides, "seed": seed})
    name = f"{overrides.get('survivor_selection', 'run')}-{seed}"
    with sessions() as session:
        run_id = db.create_run(
            session, config=config.model_dump(mode="json"), seed=config.seed, name=name
        )
        session.commit()
    return run_id


def build_study(url: str) -> None:
    """The 2 x 2 study at ``url``, driven to its end in this process."""
    sessions, engine = sessions_for(url)
    try:
        for overrides in CONDITIONS:
            for seed in SEEDS:
                create_run(sessions, seed=seed, **overrides)
        serve_runs(
            sessions, local=True, ray_address=None, poll_seconds=0.1, once=True, log=lambda _: None
        )
    finally:
        engine.dispose()


@pytest.fixture(scope="session")
def study_url(tmp_path_factory: pytest.TempPathFactory) -> str:
    url = f"sqlite:///{tmp_path_factory.mktemp('study') / 'study.sqlite'}"
    build_study(url)
    return url


@pytest.fixture(scope="session")
def unfinished_url(study_url: str, tmp_path_factory: pytest.TempPathFactory) -> str:
    source = Path(study_url.removeprefix("sqlite:///"))
    target = tmp_path_factory.mktemp("unfinished") / "study.sqlite"
    shutil.copyfile(source, target)
    url = f"sqlite:///{target}"
    sessions, engine = sessions_for(url)
    try:
        running = create_run(sessions, seed=3, **CONDITIONS[0])
        # 4 robots a generation: 10 results finish generations 0 and 1, then it dies.
        coordinator = Coordinator(sessions=sessions, dispatcher=CrashingDispatcher(10))
        with pytest.raises(Crash):
            coordinator.run(running)
        create_run(sessions, seed=4, **CONDITIONS[1])  # queued, nothing yet
    finally:
        engine.dispose()
    return url


def stats_of(url: str) -> dict[int, list[db.GenerationStatsRow]]:
    """Every run's generation_stats rows, straight from ``db``."""
    engine = db.make_engine(url)
    try:
        with db.session_factory(engine)() as session:
            return {run.id: db.generation_stats(session, run.id) for run in db.list_runs(session)}
    finally:
        engine.dispose()


def make_run(
    run_id: int,
    config: Mapping[str, Any],
    *,
    best_so_far: Sequence[float] = (1.0, 2.0),
    evaluations: Sequence[float] | None = None,
    diversity: Sequence[float] | None = None,
    diversity_paper: Sequence[float] | None = None,
    status: str = "finished",
) -> RunData:
    """A run without a database, for the pure functions."""
    size = len(best_so_far)
    values = np.asarray(best_so_far, dtype=np.float64)
    return RunData(
        id=run_id,
        name=None,
        seed=run_id,
        status=status,
        config=dict(config),
        generation=np.arange(size, dtype=np.int64),
        evaluations=np.asarray(
            evaluations if evaluations is not None else [10.0 * (g + 1) for g in range(size)],
            dtype=np.float64,
        ),
        best=values,
        mean=values / 2,
        std=np.zeros(size),
        best_so_far=values,
        diversity=np.asarray(diversity if diversity is not None else [5.0] * size, dtype=float),
        diversity_paper=np.asarray(
            diversity_paper if diversity_paper is not None else [6.5] * size, dtype=float
        ),
    )
