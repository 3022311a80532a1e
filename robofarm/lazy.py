"""Names a package exports but imports on first use (PEP 562).

``robofarm.db``, ``robofarm.worker`` and ``robofarm.coordinator`` each export many names
from many modules, and a command that needs one of them (``robofarm runs``: the listing's
queries only) must not load the rest (the ORM, MuJoCo, zss). Each package keeps a table of
its names' modules and gets its module ``__getattr__`` from here.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, homes: Mapping[str, str], namespace: dict[str, Any]
) -> Callable[[str], object]:
    """A module ``__getattr__`` for ``package``: ``name`` comes from the submodule
    ``homes[name]``, imported when the name is first asked for and then kept in
    ``namespace`` (the package's ``globals()``), so later lookups are plain attributes."""

    def __getattr__(name: str) -> object:
        home = homes.get(name)
        if home is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{home}"), name)
        namespace[name] = value
        return value

    return __getattr__
