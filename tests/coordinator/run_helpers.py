"""A tiny run driven to its end on a given dispatcher, its database dumped: the check
that a dispatcher changes nothing is that two of these dumps are equal."""

from __future__ import annotations

from robofarm import db
from robofarm.coordinator.config import build_config
from robofarm.coordinator.dispatch import Dispatcher
from robofarm.coordinator.runner import Coordinator
from tests.conftest import TINY


def dumped_run(
    url: str, dispatcher: Dispatcher, *, seed: int, robots: int = 4
) -> dict[str, object]:
    """A ``TINY`` run of ``robots`` a generation in a new database at ``url``."""
    engine = db.make_engine(url)
    try:
        db.migrate(engine)
        sessions = db.session_factory(engine)
        overrides = {**TINY, "seed": seed, "population_size": robots, "offspring_size": robots}
        config = build_config(preset="quick", overrides=overrides)
        with sessions() as session:
            run_id = db.create_run(session, config=config.model_dump(mode="json"), seed=seed)
            session.commit()
        Coordinator(sessions=sessions, dispatcher=dispatcher).run(run_id)
        with sessions() as session:
            dump: dict[str, object] = db.dump_run(session, run_id)
        return dump
    finally:
        engine.dispose()
