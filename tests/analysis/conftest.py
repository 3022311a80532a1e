"""Real tiny studies for the analysis tests: TINY runs driven by the real coordinator.

``study_url`` is 2 conditions x 2 seeds on SQLite, built once per session and only read;
``unfinished_url`` is a copy with one more run of the first condition that a crash left
``running`` after two generations, and one queued run with no generation at all.
``frames_sqlite_url`` and ``frames_postgres_url`` hold a real study (a ``studies`` row,
conditions and seeds on its runs) and a run of no study, for the frames and the docs.
"""

from __future__ import annotations

import shutil
import uuid
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from robofarm import db
from robofarm.analysis import RunData
from robofarm.coordinator.config import build_config
from robofarm.coordinator.driving import serve_runs
from robofarm.coordinator.runner import Coordinator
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


FACTORS: dict[str, list[Any]] = {
    "survivor_selection": ["elitist", "generational"],
    "learning_budget": [2, 1],
}
"""The frames' study: 2 x 2 conditions, the factors in this (the design's) order."""
STUDY_SEEDS = (1, 2)


def build_frames_study(url: str) -> tuple[int, list[int], int]:
    """At ``url``: a study (``FACTORS`` x ``STUDY_SEEDS``, its runs ids 1-8) and one run
    of no study (id 9), all driven to their end; the study's id, its runs', the loose run's."""
    from robofarm.experiments.design import parse_design
    from robofarm.experiments.studies import create_study

    sessions, engine = sessions_for(url)
    base = {k: v for k, v in TINY.items() if k not in FACTORS}
    design = parse_design(
        {
            "name": "frames",
            "preset": "quick",
            "seeds": list(STUDY_SEEDS),
            "base": {**base, "mutation.sigma": 0.2},
            "factors": FACTORS,
        }
    )
    try:
        study_id, run_ids = create_study(sessions, design)
        loose = create_run(sessions, seed=9, learning_budget=1)
        serve_runs(
            sessions, local=True, ray_address=None, poll_seconds=0.1, once=True, log=lambda _: None
        )
    finally:
        engine.dispose()
    return study_id, run_ids, loose


@pytest.fixture(scope="session")
def frames_sqlite_url(tmp_path_factory: pytest.TempPathFactory) -> str:
    url = f"sqlite:///{tmp_path_factory.mktemp('frames') / 'robofarm.sqlite'}"
    build_frames_study(url)
    return url


@pytest.fixture(scope="session")
def frames_postgres_url() -> Iterator[str]:
    """``build_frames_study`` in a PostgreSQL database of its own, dropped at the end."""
    from sqlalchemy import create_engine, text
    from sqlalchemy.pool import NullPool

    from tests.conftest import POSTGRES_ADMIN, postgres_server_up

    if not postgres_server_up():
        pytest.fail(
            f"PostgreSQL is not reachable at {POSTGRES_ADMIN}: start it (see CONTRIBUTING.md)"
        )
    name = f"robofarm_frames_{uuid.uuid4().hex[:10]}"
    # No pooled connection: the server may restart in between (test_postgres_restart).
    admin = create_engine(POSTGRES_ADMIN, isolation_level="AUTOCOMMIT", poolclass=NullPool)
    with admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    url = POSTGRES_ADMIN.rsplit("/", 1)[0] + f"/{name}"
    try:
        build_frames_study(url)
        yield url
    finally:
        with admin.connect() as connection:
            connection.execute(
                text(
                    "SELECT pg_terminate_backend(pid) FROM pg_stat_activity "
                    "WHERE datname = :n AND pid <> pg_backend_pid()"
                ),
                {"n": name},
            )
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}"'))
        admin.dispose()
