"""URL handling and per-dialect engine settings."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import text

from robofarm import db
from robofarm.db.engine import SQLITE_BUSY_TIMEOUT_MS


@pytest.mark.parametrize(
    ("url", "message"),
    [
        ("", "empty"),
        ("not a url", "cannot parse"),
        ("mysql://user@host/db", "unsupported dialect 'mysql'"),
        ("nosuchdb://x", "unsupported dialect 'nosuchdb'"),
        ("postgresql+psycopg2://u@h/d", "unsupported PostgreSQL driver 'psycopg2'"),
        ("postgresql+psycopg://u@h", "no database name"),
        ("sqlite+aiosqlite:///x.db", "unsupported SQLite driver 'aiosqlite'"),
        ("postgresql://u@h:abc/d", "cannot parse"),
        ("postgresql://u@h:99999/d", "port 99999 out of range"),
    ],
)
def test_bad_url_raises_value_error_naming_the_problem(url: str, message: str) -> None:
    with pytest.raises(ValueError, match=r"^database url: ") as caught:
        db.make_engine(url)
    assert message in str(caught.value)


@pytest.mark.parametrize("url", ["mysql://user:hunter2@host/db", "postgresql://u:hunter2@h:x/d"])
def test_bad_url_message_hides_the_password(url: str) -> None:
    with pytest.raises(ValueError, match="database url") as caught:
        db.make_engine(url)
    assert "hunter2" not in str(caught.value)


def test_url_comes_from_argument_then_environment_then_default(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.delenv(db.ENV_DATABASE_URL, raising=False)
    assert db.resolve_url() == db.DEFAULT_DATABASE_URL == "sqlite:///robofarm.sqlite"
    monkeypatch.setenv(db.ENV_DATABASE_URL, f"sqlite:///{tmp_path / 'env.sqlite'}")
    assert db.make_engine().url.database == str(tmp_path / "env.sqlite")
    assert db.make_engine("sqlite://").url.database is None


def test_postgres_urls_use_psycopg3_and_pre_ping() -> None:
    for url in ("postgresql://u@h/d", "postgres://u@h/d", "postgresql+psycopg://u@h/d"):
        engine = db.make_engine(url)
        assert engine.url.drivername == "postgresql+psycopg"
        assert engine.pool._pre_ping
        engine.dispose()


def test_sqlite_connections_use_wal_busy_timeout_and_foreign_keys(tmp_path: Path) -> None:
    engine = db.make_engine(f"sqlite:///{tmp_path / 'x.sqlite'}")
    with engine.connect() as conn:
        assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"
        assert conn.execute(text("PRAGMA busy_timeout")).scalar() == SQLITE_BUSY_TIMEOUT_MS
        assert conn.execute(text("PRAGMA foreign_keys")).scalar() == 1
    engine.dispose()


def test_session_factory_keeps_objects_usable_after_commit(sessions: db.SessionFactory) -> None:
    with sessions() as session:
        run_id = db.create_run(session, config={}, seed=3, name=None)
        session.commit()
        row = db.get_run(session, run_id)
    assert row is not None and row.seed == 3


def test_postgres_password_comes_from_a_secret_file_unless_the_url_has_one(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from robofarm.db.engine import ENV_PASSWORD_FILE, parse_url

    secret = tmp_path / "pg_password"
    secret.write_text("s3cret\n")
    monkeypatch.setenv(ENV_PASSWORD_FILE, str(secret))
    assert parse_url("postgresql://robofarm@postgres/robofarm").password == "s3cret"
    assert parse_url("postgresql://robofarm:own@postgres/robofarm").password == "own"
    assert parse_url("sqlite:///x.db").password is None
    secret.write_text("\n")
    with pytest.raises(ValueError, match=f"^{ENV_PASSWORD_FILE}=.*empty"):
        parse_url("postgresql://robofarm@postgres/robofarm")
    monkeypatch.setenv(ENV_PASSWORD_FILE, str(tmp_path / "missing"))
    with pytest.raises(ValueError, match=f"^{ENV_PASSWORD_FILE}=.*cannot read"):
        parse_url("postgresql://robofarm@postgres/robofarm")
