"""The ``robofarm.genome/1`` JSON format: what users write by hand and tools exchange.

Parsing is strict (an unknown key or a wrong type is refused, naming the node's path) so a
typo never silently becomes a different robot. Writing is canonical (every slot present,
``null`` where empty, fixed key order), so ``dumps(loads(text)) == text`` for canonical text
and ``loads(dumps(g)) == g`` for every genome.

A genome is refused only for what it says, never for the body it grows into: modules whose
cell is taken or that exceed the builder's cap are valid genome (the paper keeps them, and
:func:`robot.develop` skips them), so any genome an operator can produce reads back.
"""

from __future__ import annotations

import json
import math
from typing import Any

from robofarm.robot.errors import GenomeError
from robofarm.robot.genome import (
    BRICK_SLOTS,
    CORE_SLOTS,
    HINGE_SLOTS,
    MIRROR_PHASES,
    ROTATIONS,
    Brick,
    Core,
    Genome,
    Hinge,
    Module,
    Node,
)

FORMAT = "robofarm.genome/1"


def to_dict(genome: Genome) -> dict[str, Any]:
    return {"format": FORMAT, "mirror_phase": genome.mirror_phase, "core": _node_dict(genome.core)}


def _node_dict(node: Node) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if isinstance(node, Brick | Hinge):
        out["module"] = node.kind
        out["rotation"] = node.rotation
    if isinstance(node, Hinge):
        out["amplitude"] = node.amplitude
        out["phase"] = node.phase
    for slot in node.slots:
        child = getattr(node, slot)
        out[slot] = None if child is None else _node_dict(child)
    return out


def dumps(genome: Genome, *, indent: int | None = None) -> str:
    return json.dumps(to_dict(genome), indent=indent)


TOO_DEEP = (
    "nested too deep: modules chained hundreds of levels deep are past any body the "
    "builder makes (it builds 21 modules at most)"
)


def loads(text: str) -> Genome:
    """Parse and validate the text of a genome."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise GenomeError(
            "genome", f"not valid JSON (line {error.lineno}, column {error.colno}: {error.msg})"
        ) from None
    except RecursionError:
        raise GenomeError("genome", TOO_DEEP) from None
    except ValueError:  # Python refuses to convert integers of more than 4,300 digits
        raise GenomeError("genome", "holds an integer of more than 4,300 digits") from None
    try:
        return from_dict(data)
    except RecursionError:
        raise GenomeError("genome", TOO_DEEP) from None


def from_dict(data: object) -> Genome:
    if not isinstance(data, dict):
        raise GenomeError("genome", "must be a JSON object")
    _check_keys(data, {"format", "mirror_phase", "core"}, "genome")
    if data.get("format") != FORMAT:
        raise GenomeError("format", f"must be {FORMAT!r}, got {data.get('format')!r}")
    phase = data.get("mirror_phase", "same")
    if phase not in MIRROR_PHASES:
        raise GenomeError("mirror_phase", f"must be one of {', '.join(MIRROR_PHASES)}")
    if "core" not in data:
        raise GenomeError("core", "is required")
    core = _parse_core(data["core"])
    return Genome(core=core, mirror_phase=phase)


def _check_keys(data: dict[str, Any], allowed: set[str], path: str) -> None:
    for key in data:
        if key not in allowed:
            expected = ", ".join(sorted(allowed))
            raise GenomeError(f"{path}.{key}", f"unknown key (expected one of: {expected})")


def _parse_core(data: object) -> Core:
    if not isinstance(data, dict):
        raise GenomeError("core", "must be an object")
    _check_keys(data, {"module", *CORE_SLOTS}, "core")
    if data.get("module", "core") != "core":
        raise GenomeError("core.module", "must be 'core' (or left out)")
    slots = {slot: _parse_child(data.get(slot), f"core.{slot}") for slot in CORE_SLOTS}
    return Core(**slots)


def _parse_child(data: object, path: str) -> Module | None:
    if data is None:
        return None
    if not isinstance(data, dict):
        raise GenomeError(path, "must be an object or null")
    kind = data.get("module")
    if kind not in ("brick", "hinge"):
        raise GenomeError(f"{path}.module", "must be one of brick, hinge")
    rotation = data.get("rotation", 0)
    if isinstance(rotation, bool) or not isinstance(rotation, int) or rotation not in ROTATIONS:
        raise GenomeError(f"{path}.rotation", "must be one of 0, 90, 180, 270")
    if kind == "brick":
        _check_keys(data, {"module", "rotation", *BRICK_SLOTS}, path)
        slots = {slot: _parse_child(data.get(slot), f"{path}.{slot}") for slot in BRICK_SLOTS}
        return Brick(rotation=rotation, **slots)
    _check_keys(data, {"module", "rotation", "amplitude", "phase", *HINGE_SLOTS}, path)
    amplitude = _unit(data, "amplitude", path)
    phase = _unit(data, "phase", path)
    front = _parse_child(data.get("front"), f"{path}.front")
    return Hinge(rotation=rotation, amplitude=amplitude, phase=phase, front=front)


def _unit(data: dict[str, Any], key: str, path: str) -> float:
    if key not in data:
        raise GenomeError(f"{path}.{key}", "is required for a hinge")
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise GenomeError(f"{path}.{key}", "must be a number in [0, 1]")
    if not math.isfinite(value) or not 0.0 <= value <= 1.0:
        raise GenomeError(f"{path}.{key}", f"must be a number in [0, 1], got {value}")
    return float(value)
