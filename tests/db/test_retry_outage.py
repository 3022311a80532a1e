"""A database outage up to the lease length costs nothing but time, and each retry logs
one line with the driver's reason, never the SQL statement."""

from __future__ import annotations

import logging

import pytest
from sqlalchemy.exc import OperationalError

from robofarm import db
from robofarm.db.retry import DEFAULT_PATIENCE_SECONDS

SQL = "INSERT INTO samples (run_id, robot_id, idx, params, fitness) VALUES (?, ?, ?, ?, ?)"


def _outage(seconds: float) -> tuple[list[float], object]:
    """A transaction that fails until ``seconds`` of waiting have passed."""
    waits: list[float] = []

    def step() -> str:
        if sum(waits) < seconds:
            raise OperationalError(
                SQL, [(1, 2, 3, "[0.5]", 0.1)] * 50, Exception("database is locked")
            )
        return "written"

    return waits, step


def test_an_outage_of_the_lease_length_is_waited_out(caplog: pytest.LogCaptureFixture) -> None:
    waits, step = _outage(65.0)  # the 60-s lease, and then some
    with caplog.at_level(logging.WARNING, logger="robofarm.db.retry"):
        assert db.with_retries(step, sleep=waits.append) == "written"  # type: ignore[arg-type]
    assert sum(waits) >= 65.0
    assert caplog.records, "no retry was logged"
    for record in caplog.records:
        line = record.getMessage()
        assert "\n" not in line and "INSERT" not in line and "[parameters" not in line
        assert line.endswith("database is locked")


def test_a_longer_outage_gives_up_with_one_line() -> None:
    waits, step = _outage(1_000.0)
    with pytest.raises(db.TransientError) as caught:
        db.with_retries(step, sleep=waits.append)  # type: ignore[arg-type]
    assert DEFAULT_PATIENCE_SECONDS >= 60.0 and sum(waits) <= DEFAULT_PATIENCE_SECONDS
    message = str(caught.value)
    assert "\n" not in message and "INSERT" not in message
    assert message.endswith("s): database is locked")


def test_a_coordinators_patience_follows_its_lease() -> None:
    """One and a half leases, never less than the default's 90 s: a longer lease waits
    out a longer outage."""
    from robofarm.coordinator.dispatch import LocalDispatcher
    from robofarm.coordinator.runner import Coordinator

    assert db.patience_for(60.0) == DEFAULT_PATIENCE_SECONDS == 90.0
    assert db.patience_for(1.0) == 90.0 and db.patience_for(300.0) == 450.0
    sessions = db.session_factory(db.make_engine("sqlite://"))
    for lease, patience in ((60.0, 90.0), (300.0, 450.0)):
        coordinator = Coordinator(sessions=sessions, dispatcher=LocalDispatcher(), lease_ttl=lease)
        assert coordinator.patience == patience
