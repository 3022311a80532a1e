"""A PostgreSQL that restarts mid-run costs retries, not the run.

The server is really restarted (``pg_ctlcluster ... restart``, about 2.5 s here), twice:
once as a generation's last result comes in, so that recording it, writing the
generation and creating the next one meet the outage, and once in the middle of a
generation. The run must end ``finished`` with the database of an undisturbed run of the
same seed, and the log must show that retries were needed, so the test cannot pass by
missing the outage.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import threading
import time
import uuid
from collections.abc import Iterator, Sequence

import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.pool import NullPool

from robofarm import db
from robofarm.coordinator.config import build_config
from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.coordinator.runner import Coordinator
from robofarm.worker.task import TaskRequest, TaskResult
from tests.conftest import POSTGRES_ADMIN, TINY, postgres_server_up

pytestmark = [pytest.mark.postgres, pytest.mark.slow]

CONFIG = {**TINY, "learning_budget": 2, "duration": 1.0, "generations": 3}
RESTART_AFTER = (4, 10)
"""Results after which the server restarts: the last of generation 0 (4 robots), then the
middle of generation 2."""
CLUSTERS = "/etc/postgresql"


def _cluster_command(action: str) -> list[str]:
    versions = sorted(os.listdir(CLUSTERS))
    return ["pg_ctlcluster", "--skip-systemctl-redirect", versions[-1], "main", action]


def _wait_for(up: bool, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if postgres_server_up() == up:
            return True
        time.sleep(0.05)
    return False


class RestartingDispatcher:
    """Evaluates locally and, after the chosen results, restarts the server in the
    background and waits until it is down before handing over the next result, so that
    the coordinator's next transactions are sure to meet the outage."""

    def __init__(self, after: Sequence[int]) -> None:
        self._after = set(after)
        self._count = 0
        self._local = LocalDispatcher()
        self.restarts: list[subprocess.CompletedProcess[str]] = []
        self.threads: list[threading.Thread] = []

    def _restart(self) -> None:
        self.restarts.append(
            subprocess.run(_cluster_command("restart"), capture_output=True, text=True, timeout=60)
        )

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        for result in self._local.run(requests):
            self._count += 1
            if self._count in self._after:
                thread = threading.Thread(target=self._restart, name="pg-restart")
                self.threads.append(thread)
                thread.start()
                if not _wait_for(up=False, timeout=20):
                    raise RuntimeError("the server did not go down for the restart")
            yield result

    def close(self) -> None:
        return None


@pytest.fixture
def fresh_postgres_url() -> Iterator[str]:
    """Like conftest's ``postgres_url``, but its admin connections are never pooled: a
    pooled one would be dead after the restart and fail the teardown's DROP DATABASE."""
    if not postgres_server_up():
        pytest.fail(
            f"PostgreSQL is not reachable at {POSTGRES_ADMIN}: start it (see CONTRIBUTING.md)"
        )
    name = f"robofarm_t_{uuid.uuid4().hex[:10]}"
    admin = create_engine(POSTGRES_ADMIN, isolation_level="AUTOCOMMIT", poolclass=NullPool)
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield admin.url.set(database=name).render_as_string(hide_password=False)
    finally:
        _wait_for(up=True, timeout=30)
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


def _new_run(sessions: db.SessionFactory) -> int:
    config = build_config(preset="quick", overrides={**CONFIG, "seed": 31})
    with sessions() as session:
        run_id = db.create_run(session, config=config.model_dump(mode="json"), seed=config.seed)
        session.commit()
    return run_id


def _dump(sessions: db.SessionFactory, run_id: int) -> dict:  # type: ignore[type-arg]
    with sessions() as session:
        return db.dump_run(session, run_id)


def test_a_postgres_restart_mid_run_costs_retries_not_the_run(
    fresh_postgres_url: str, caplog: pytest.LogCaptureFixture
) -> None:
    if shutil.which("pg_ctlcluster") is None or not os.path.isdir(CLUSTERS):
        pytest.skip("needs pg_ctlcluster (Debian's postgresql-common) to restart the server")
    engine = db.make_engine(fresh_postgres_url)
    db.migrate(engine)
    sessions = db.session_factory(engine)
    reference = _new_run(sessions)
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(reference)
    run_id = _new_run(sessions)
    dispatcher = RestartingDispatcher(RESTART_AFTER)
    caplog.set_level(logging.WARNING, logger="robofarm.db.retry")
    try:
        Coordinator(sessions=sessions, dispatcher=dispatcher).run(run_id)
    finally:
        for thread in dispatcher.threads:
            thread.join(timeout=60)
        if not _wait_for(up=True, timeout=30):
            subprocess.run(_cluster_command("start"), capture_output=True, timeout=60)
            assert _wait_for(up=True, timeout=30), "PostgreSQL did not come back"
    assert [r.returncode for r in dispatcher.restarts] == [0] * len(RESTART_AFTER), [
        r.stderr for r in dispatcher.restarts
    ]
    retries = [r for r in caplog.records if "transient database error" in r.getMessage()]
    assert retries, "the restarts never met a transaction: nothing was tested"
    with sessions() as session:
        run = db.get_run(session, run_id)
    assert run is not None and run.status == "finished" and run.lease_owner is None
    assert _dump(sessions, run_id) == _dump(sessions, reference)
    engine.dispose()


# ---- an outage of most of the lease length ---------------------------------------------

OUTAGE_SECONDS = 40.0
"""How long the server stays stopped: well past the ~15 s the retries used to last
(0.5 + 1 + 2 + 4 + 8 s), and within the 60-s lease. Every PostgreSQL test running at that
moment is disturbed too, so it is kept as short as proves the point."""
OUTAGE_AFTER = 4
"""The last result of generation 0: recording it, writing the generation and creating the
next one meet the outage."""
SQL_WORDS = ("INSERT", "UPDATE", "SELECT", "DELETE", "[parameters", "[SQL")


class StoppingDispatcher:
    """Evaluates locally and, after result ``after``, stops the server, waits until it is
    down, and starts it again ``seconds`` later in the background; results go on being
    handed over meanwhile, so the coordinator meets the outage."""

    def __init__(self, after: int, seconds: float) -> None:
        self._after, self._seconds = after, seconds
        self._count = 0
        self._local = LocalDispatcher()
        self.commands: list[subprocess.CompletedProcess[str]] = []
        self.down_at = self.up_at = 0.0
        self.thread: threading.Thread | None = None

    def _start_later(self) -> None:
        time.sleep(self._seconds)
        self.up_at = time.monotonic()
        self.commands.append(
            subprocess.run(_cluster_command("start"), capture_output=True, text=True, timeout=60)
        )

    def run(
        self, requests: Sequence[TaskRequest], *, stop: threading.Event | None = None
    ) -> Iterator[TaskResult]:
        for result in self._local.run(requests):
            self._count += 1
            if self._count == self._after:
                self.commands.append(
                    subprocess.run(
                        _cluster_command("stop"), capture_output=True, text=True, timeout=60
                    )
                )
                if not _wait_for(up=False, timeout=20):
                    raise RuntimeError("the server did not go down")
                self.down_at = time.monotonic()
                self.thread = threading.Thread(target=self._start_later, name="pg-start")
                self.thread.start()
            yield result

    def close(self) -> None:
        return None


def test_an_outage_within_the_lease_costs_the_run_nothing_but_time(
    fresh_postgres_url: str, caplog: pytest.LogCaptureFixture
) -> None:
    """The server stopped for 40 s mid-run: the run still ends ``finished`` with the
    database of an undisturbed run of the same seed, and every retry is one log line with
    the driver's reason, never the SQL statement or a traceback."""
    if shutil.which("pg_ctlcluster") is None or not os.path.isdir(CLUSTERS):
        pytest.skip("needs pg_ctlcluster (Debian's postgresql-common) to stop the server")
    engine = db.make_engine(fresh_postgres_url)
    db.migrate(engine)
    sessions = db.session_factory(engine)
    reference = _new_run(sessions)
    Coordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(reference)
    run_id = _new_run(sessions)
    dispatcher = StoppingDispatcher(OUTAGE_AFTER, OUTAGE_SECONDS)
    caplog.set_level(logging.WARNING)
    try:
        Coordinator(sessions=sessions, dispatcher=dispatcher).run(run_id)
    finally:
        if dispatcher.thread is not None:
            dispatcher.thread.join(timeout=OUTAGE_SECONDS + 60)
        if not _wait_for(up=True, timeout=30):
            subprocess.run(_cluster_command("start"), capture_output=True, timeout=60)
            assert _wait_for(up=True, timeout=30), "PostgreSQL did not come back"
    assert [c.returncode for c in dispatcher.commands] == [0, 0], [
        c.stderr for c in dispatcher.commands
    ]
    assert dispatcher.up_at - dispatcher.down_at >= OUTAGE_SECONDS
    with sessions() as session:
        run = db.get_run(session, run_id)
    assert run is not None and run.status == "finished" and run.lease_owner is None
    assert _dump(sessions, run_id) == _dump(sessions, reference)
    engine.dispose()

    retries = [r for r in caplog.records if r.name == "robofarm.db.retry"]
    assert retries, "the outage never met a transaction: nothing was tested"
    span = retries[-1].created - retries[0].created
    assert span >= OUTAGE_SECONDS - 10, f"the retries lasted {span:.0f} s: no long outage met"
    for record in caplog.records:  # every warning of the run, the retries' and any other
        line = record.getMessage()
        assert "\n" not in line and record.exc_info is None, (record.name, line)
        assert not any(word in line for word in SQL_WORDS), (record.name, line)
    for record in retries:
        assert record.getMessage().startswith("transient database error (attempt ")
