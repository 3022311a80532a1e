"""Making a run from the command line: its config (preset, ``--config``, ``--set``,
``--seed``) validated, then its row in the database.

Kept apart from ``robofarm.coordinator.driving`` (which drives runs, and so imports the dispatcher,
the
learner and through them scikit-optimize) so that a rejected ``--set`` is reported at
once: validating a config imports pydantic and the presets, never Ray, MuJoCo or skopt
(nor the database layer, which ``create_run`` imports when it is called).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from robofarm.coordinator.config import ConfigError, RunConfig, build_config, parse_value

if TYPE_CHECKING:
    from robofarm.db import SessionFactory


def parse_sets(items: Sequence[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set {item!r}: expected key=value")
        try:
            out[key.strip()] = parse_value(value.strip())
        except ConfigError as error:
            raise ConfigError(f"--set {key.strip()}: {error}") from None
    return out


def read_config_file(path: str | None) -> dict[str, Any]:
    if path is None:
        return {}
    try:
        with open(path, encoding="utf-8") as handle:
            data = json.load(handle)
    except OSError as error:
        raise ConfigError(f"{path}: cannot read ({error.strerror})") from None
    except json.JSONDecodeError as error:
        raise ConfigError(f"{path}: not valid JSON (line {error.lineno}: {error.msg})") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deep") from None
    except ValueError:  # an integer of more than 4,300 digits
        raise ConfigError(f"{path}: holds an integer of more than 4,300 digits") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: must hold a JSON object of config keys")
    return data


def make_config(
    *, preset: str, config_file: str | None, sets: Sequence[str], seed: int | None
) -> RunConfig:
    """Validate everything before any database is touched: no half-written runs."""
    overrides = parse_sets(sets)
    if seed is not None:
        overrides["seed"] = seed
    return build_config(preset=preset, base=read_config_file(config_file), overrides=overrides)


def create_run(sessions: SessionFactory, *, config: RunConfig, name: str | None) -> int:
    from robofarm import db
    from robofarm.worker.stack import current

    with sessions() as session:
        run_id = db.create_run(
            session,
            config=config.model_dump(mode="json"),
            seed=config.seed,
            name=name,
            stack=current().as_dict(),  # the software that will simulate it
        )
        session.commit()
    return run_id
