"""Turning a robot into MuJoCo physics and a fitness: model, terrain, controller, learning.

Workers are stateless: a task gets a genome and seeds, returns numbers, and never touches
the database, so any number of them on any machine give the same results.
"""

from robofarm.worker.model import RobotModel, build_spec, compile_robot, mjcf
from robofarm.worker.presets import FAST, PAPER, PRESETS, PhysicsPreset, get_preset
from robofarm.worker.simulation import Evaluation, Simulator, evaluate_genome, simulator_for
from robofarm.worker.terrain import Terrain, TerrainSettings, make_terrain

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
