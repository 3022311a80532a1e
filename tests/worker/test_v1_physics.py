"""Runs recorded before the paper's model was reproduced keep their physics, bit for bit.

The expected values were computed with robofarm at commit 7cd5a8c (the last one before
the change), its ``fast`` and ``paper`` presets, on the robot in ``data/v1_robot.json``;
``fast-v1`` and ``paper-v1`` must give exactly those numbers, so ``robofarm recheck`` of an
old run still reproduces its recorded fitness.
"""

from pathlib import Path

from robofarm import robot
from robofarm.worker.presets import FAST_V1, PAPER, PAPER_V1
from robofarm.worker.simulation import evaluate_genome

ROBOT = Path(__file__).with_name("data") / "v1_robot.json"


def test_v1_presets_reproduce_the_old_physics_bit_for_bit() -> None:
    genome = robot.loads(ROBOT.read_text(encoding="utf-8"))
    assert evaluate_genome(genome, FAST_V1.with_duration(4.0)).fitness == -0.14458208728400912
    assert evaluate_genome(genome, PAPER_V1.with_duration(2.0)).fitness == -0.25975723502384973


def test_the_paper_preset_is_a_different_model() -> None:
    genome = robot.loads(ROBOT.read_text(encoding="utf-8"))
    new = evaluate_genome(genome, PAPER.with_duration(2.0))
    assert new.displacement != -0.25975723502384973
