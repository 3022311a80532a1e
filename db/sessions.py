"""Sessions: the ORM's unit of work over an engine (``db.engine``), kept apart from it so
that a read in SQLAlchemy Core (``robofarm runs``, ``db.listing``) makes an engine without
importing the ORM.
"""

from __future__ import annotations

from typing import TypeAlias

from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

__all__ = ["SessionFactory", "session_factory"]

SessionFactory: TypeAlias = sessionmaker[Session]
"""What ``session_factory`` returns; callers type their parameters with it."""


def session_factory(engine: Engine) -> SessionFactory:
    """Sessions bound to ``engine``. ``expire_on_commit=False`` because query functions
    return plain snapshots anyway and callers commit then keep using them."""
    return sessionmaker(bind=engine, expire_on_commit=False)
