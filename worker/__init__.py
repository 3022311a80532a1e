"""Turning a robot into MuJoCo physics and a fitness: model, terrain, controller, learning.

Workers are stateless: a task gets a genome and seeds, returns numbers, and never touches
the database, so any number of them on any machine give the same results.

The names below are imported on first use (PEP 562): ``robofarm.worker.presets`` is what
a run's config and the command line need, and importing the package must not pull MuJoCo
(``model``, ``simulation``) in with it, or ``robofarm --help`` and rejecting a bad
``--set`` would wait for it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from robofarm.lazy import lazy_exports

if TYPE_CHECKING:
    from robofarm.worker.model import RobotModel, build_spec, compile_robot, mjcf
    from robofarm.worker.presets import FAST, PAPER, PRESETS, PhysicsPreset, get_preset
    from robofarm.worker.simulation import Evaluation, Simulator, evaluate_genome, simulator_for
    from robofarm.worker.terrain import Terrain, TerrainSettings, make_terrain

_HOMES = {
    **dict.fromkeys(("RobotModel", "build_spec", "compile_robot", "mjcf"), "model"),
    **dict.fromkeys(("FAST", "PAPER", "PRESETS", "PhysicsPreset", "get_preset"), "presets"),
    **dict.fromkeys(("Evaluation", "Simulator", "evaluate_genome", "simulator_for"), "simulation"),
    **dict.fromkeys(("Terrain", "TerrainSettings", "make_terrain"), "terrain"),
}

__all__ = [
    "FAST",
    "PAPER",
    "PRESETS",
    "Evaluation",
    "PhysicsPreset",
    "RobotModel",
    "Simulator",
    "Terrain",
    "TerrainSettings",
    "build_spec",
    "compile_robot",
    "evaluate_genome",
    "get_preset",
    "make_terrain",
    "mjcf",
    "simulator_for",
]


__getattr__ = lazy_exports(__name__, _HOMES, globals())
