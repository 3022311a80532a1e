"""Turning a ``RunCreate`` into a ``RunConfig``, or into a 422 naming the request field.

The config is validated by ``coordinator.config.build_config``, the function behind
``robofarm run``, so the API and the CLI accept and refuse exactly the same configs, with
the same words: each error's ``msg`` is the CLI's message for it. What the API adds is
``loc``: the place in the request body that caused the error (the override key, or
``seed``), in the same shape as FastAPI's own validation errors.
"""

from __future__ import annotations

from typing import Any

from fastapi.exceptions import RequestValidationError

from robofarm.api.schemas import RunCreate
from robofarm.coordinator.config import ConfigError, ConfigIssue, RunConfig, build_config
from robofarm.coordinator.limits import Limits

Loc = tuple[str | int, ...]


def run_config(body: RunCreate, *, limits: Limits | None = None) -> RunConfig:
    """The validated config of ``body`` within ``limits`` (default: the environment's);
    raises ``RequestValidationError`` (HTTP 422)."""
    overrides: dict[str, Any] = dict(body.overrides)
    if body.seed is not None:
        overrides["seed"] = body.seed  # after the overrides, as `--seed` beats `--set seed=`
    try:
        return build_config(preset=body.preset, overrides=overrides, limits=limits)
    except ConfigError as error:
        issues = error.issues or (ConfigIssue((), str(error)),)
        raise RequestValidationError([_error(issue, body) for issue in issues]) from None


def _error(issue: ConfigIssue, body: RunCreate) -> dict[str, Any]:
    loc, given = _locate(issue.path, body)
    error: dict[str, Any] = {"type": issue.kind, "loc": loc, "msg": str(issue)}
    if given is not _MISSING:
        error["input"] = given
    return error


_MISSING = object()


def _locate(path: tuple[str | int, ...], body: RunCreate) -> tuple[Loc, object]:
    """Where in the body the config field ``path`` came from, and the value given there.

    The seed field wins over an override of ``seed`` (it is applied last); otherwise the
    longest override key that ``path`` starts with (``mutation.sigma``, or ``mutation``
    holding a nested object). A rule between fields (an empty path) or about a section
    whose keys were given one by one points at ``overrides`` as a whole; its ``msg`` names
    the fields.
    """
    names = [str(part) for part in path]
    if names[:1] == ["seed"] and body.seed is not None:
        return ("body", "seed"), body.seed
    best: str | None = None
    for key in body.overrides:
        parts = key.split(".")
        if names[: len(parts)] == parts and (best is None or len(parts) > len(best.split("."))):
            best = key
    if best is None:
        return ("body", "overrides"), _MISSING
    rest = tuple(path[len(best.split(".")) :])
    return ("body", "overrides", best, *rest), body.overrides[best]
