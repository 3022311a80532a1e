"""``robofarm resume`` right after a SIGKILL: a lease held by a dead process on this host
is taken over at once; a live holder's is refused with how long to wait, or waited for
with ``--wait``."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from robofarm import db
from robofarm.cli import main
from robofarm.coordinator.config import build_config
from robofarm.coordinator.takeover import Holder
from tests.conftest import TINY


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


@pytest.fixture
def live_pid() -> Iterator[int]:
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    yield child.pid
    child.kill()
    child.wait()


def _leased_run(url: str, owner: str, ttl: float) -> int:
    engine = db.make_engine(url)
    db.migrate(engine)
    sessions = db.session_factory(engine)
    config = build_config(preset="quick", overrides={**TINY, "generations": 0})
    with sessions() as session:
        run_id = db.create_run(session, config=config.model_dump(mode="json"), seed=1)
        assert db.claim_run(session, run_id, owner, ttl)
        session.commit()
    engine.dispose()
    return run_id


def test_the_owner_string_names_host_and_pid(live_pid: int) -> None:
    host = socket.gethostname()
    assert Holder.parse(f"{host}:{live_pid}:abcd") == Holder(host=host, pid=live_pid)
    assert Holder.parse("no pid here") is None and Holder.parse(None) is None
    assert not Holder(host=host, pid=live_pid).is_dead_here()
    assert Holder(host=host, pid=_dead_pid()).is_dead_here()
    assert not Holder(host="elsewhere", pid=_dead_pid()).is_dead_here()


def test_a_dead_local_holder_is_taken_over_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url = f"sqlite:///{tmp_path / 'r.sqlite'}"
    run_id = _leased_run(url, f"{socket.gethostname()}:{_dead_pid()}:0badf00d", ttl=600)
    started = time.monotonic()
    assert main(["resume", str(run_id), "--db", url, "--local"]) == 0
    assert time.monotonic() - started < 60
    assert "is gone: taking over" in capsys.readouterr().err


def test_a_live_holder_is_refused_with_the_time_to_wait(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], live_pid: int
) -> None:
    url = f"sqlite:///{tmp_path / 'r.sqlite'}"
    run_id = _leased_run(url, f"{socket.gethostname()}:{live_pid}:00c0ffee", ttl=600)
    assert main(["resume", str(run_id), "--db", url, "--local"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert ", in 600 s)" in err or ", in 599 s)" in err
    assert f"`robofarm resume {run_id} --db {url} --local --wait`" in err


def test_wait_takes_over_once_the_lease_expires(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], live_pid: int
) -> None:
    url = f"sqlite:///{tmp_path / 'r.sqlite'}"
    run_id = _leased_run(url, f"{socket.gethostname()}:{live_pid}:00c0ffee", ttl=2)
    started = time.monotonic()
    assert main(["resume", str(run_id), "--db", url, "--local", "--wait"]) == 0
    assert time.monotonic() - started >= 1.0
