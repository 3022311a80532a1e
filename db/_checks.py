"""Argument checks shared by the query modules: each returns the value as it will be
stored or raises ``ValueError`` naming the argument, so that bad input never reaches the
database as a driver error or a silent truncation. Pure Python, no SQL.
"""

from __future__ import annotations

import json
import math
import numbers
from collections.abc import Mapping, Sequence
from datetime import datetime, timedelta
from typing import Any, Final, cast

from robofarm.db.models import RUN_STATUSES
from robofarm.db.types import utcnow

_INT32: Final = 2**31
_INT64: Final = 2**63


def _int(name: str, value: object, *, minimum: int | None = None, bits: int = 64) -> int:
    """An integer argument (numpy integers welcome, bools not), range-checked so that the
    database never silently truncates or rejects it with a driver error."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name}: expected an integer, got {value!r}")
    number = int(value)
    limit = _INT32 if bits == 32 else _INT64
    if not -limit <= number < limit:
        raise ValueError(f"{name}: {number} does not fit a {bits}-bit integer column")
    if minimum is not None and number < minimum:
        raise ValueError(f"{name}: must be >= {minimum}, got {number}")
    return number


def _float(name: str, value: object) -> float:
    """A finite float: SQLite stores NaN as NULL and JSON has no inf, so neither may enter."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name}: must be finite, got {number!r}")
    return number


def _floats(name: str, values: object) -> list[float]:
    if isinstance(values, str | bytes) or not isinstance(values, Sequence):
        raise ValueError(f"{name}: expected a sequence of numbers, got {type(values).__name__}")
    out = []
    for i, value in enumerate(values):
        # Plain finite floats, nearly every value a run writes, skip the general check.
        if type(value) is float and math.isfinite(value):
            out.append(value)
        else:
            out.append(_float(f"{name}[{i}]", value))
    return out


def _text(name: str, value: object, *, max_length: int | None = None) -> str:
    if not isinstance(value, str):
        raise ValueError(f"{name}: expected a string, got {type(value).__name__}")
    if max_length is not None and len(value) > max_length:
        raise ValueError(f"{name}: at most {max_length} characters, got {len(value)}")
    return value


def _optional_text(name: str, value: object, *, max_length: int | None = None) -> str | None:
    return None if value is None else _text(name, value, max_length=max_length)


def _owner(owner: object) -> str:
    text = _text("owner", owner, max_length=200)
    if not text:
        raise ValueError("owner: must not be empty")
    return text


def _ttl(ttl_seconds: object) -> timedelta:
    seconds = _float("ttl_seconds", ttl_seconds)
    if seconds <= 0:
        raise ValueError(f"ttl_seconds: must be > 0, got {seconds}")
    return timedelta(seconds=seconds)


def _now(now: datetime | None) -> datetime:
    if now is None:
        return utcnow()
    if not isinstance(now, datetime) or now.tzinfo is None or now.utcoffset() is None:
        raise ValueError(f"now: expected an aware datetime, got {now!r}")
    return now


def _run_status(status: object, name: str = "status") -> str:
    if status not in RUN_STATUSES:
        raise ValueError(f"{name}: expected one of {', '.join(RUN_STATUSES)}, got {status!r}")
    return str(status)


def _json_object(name: str, value: object) -> dict[str, Any]:
    """A JSON object, normalised through a JSON round trip so that what ``get_run`` returns
    equals what was stored (tuples become lists, keys strings)."""
    if not isinstance(value, Mapping):
        raise ValueError(f"{name}: expected a JSON object (dict), got {type(value).__name__}")
    try:
        normalised = json.loads(json.dumps(value, allow_nan=False))
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name}: not JSON-serialisable ({error})") from None
    return cast(dict[str, Any], normalised)


def _genome(name: str, value: object) -> str:
    text = _text(name, value)
    try:
        json.loads(text)
    except ValueError as error:
        raise ValueError(f"{name}: not valid JSON ({error})") from None
    return text


def _stack_values(stack: Mapping[str, Any] | None) -> dict[str, Any]:
    if stack is None:
        return {"stack": None, "fingerprint": None}
    stored = _json_object("stack", stack)
    fingerprint = stored.get("fingerprint")
    if not isinstance(fingerprint, str) or not 0 < len(fingerprint) <= 32:
        raise ValueError(
            f"stack.fingerprint: expected a string of 1-32 characters, got {fingerprint!r}"
        )
    return {"stack": stored, "fingerprint": fingerprint}
