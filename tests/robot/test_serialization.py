import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robofarm import robot
from robofarm.robot import Brick, Core, Genome, GenomeError, Hinge
from tests.robot.strategies import genomes

EXAMPLE = """{"format": "robofarm.genome/1", "mirror_phase": "same",
 "core": {"front": null, "back": null,
          "sides": {"module": "hinge", "rotation": 0, "amplitude": 0.6, "phase": 0.25,
                    "front": {"module": "brick", "rotation": 90, "front": null, "left": null,
                              "right": null, "up": null, "down": null}}}}"""


def test_issue_example_parses_into_the_tree_it_describes() -> None:
    genome = robot.loads(EXAMPLE)
    assert genome == Genome(
        core=Core(sides=Hinge(rotation=0, amplitude=0.6, phase=0.25, front=Brick(rotation=90))),
        mirror_phase="same",
    )
    assert robot.body_size(genome) == 5


def test_missing_slots_equal_null() -> None:
    short = '{"format": "robofarm.genome/1", "core": {"front": {"module": "brick"}}}'
    assert robot.loads(short) == Genome(core=Core(front=Brick()))


def test_canonical_text_round_trips_exactly() -> None:
    genome = robot.loads(EXAMPLE)
    text = robot.dumps(genome)
    assert robot.dumps(robot.loads(text)) == text
    assert json.loads(text)["core"]["front"] is None


@settings(max_examples=60, deadline=None)
@given(st.integers(min_value=0, max_value=2**32 - 1))
def test_random_and_mutated_genomes_round_trip(seed: int) -> None:
    rng = np.random.default_rng(seed)
    genome = robot.random_genome(rng)
    for _ in range(3):
        genome = robot.mutate(genome, rng)
        assert robot.loads(robot.dumps(genome)) == genome


def _with(path: list[str], key: str, value: object) -> str:
    data = json.loads(EXAMPLE)
    node = data
    for part in path:
        node = node[part]
    node[key] = value
    return json.dumps(data)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            _with(["core", "sides", "front"], "rotation", 45),
            "core.sides.front.rotation: must be one of 0, 90, 180, 270",
        ),
        (
            _with(["core", "sides"], "amplitude", 1.5),
            "core.sides.amplitude: must be a number in [0, 1]",
        ),
        (_with(["core", "sides"], "phase", "x"), "core.sides.phase: must be a number in [0, 1]"),
        (_with(["core", "sides"], "colour", "red"), "core.sides.colour: unknown key"),
        (
            _with(["core", "sides", "front"], "module", "wheel"),
            "core.sides.front.module: must be one of",
        ),
        (_with(["core"], "left", None), "core.left: unknown key"),
        (_with([], "format", "robofarm.genome/2"), "format: must be 'robofarm.genome/1'"),
        (_with([], "mirror_phase", "inverse"), "mirror_phase: must be one of same, opposite"),
        ("[1, 2]", "genome: must be a JSON object"),
        ("{not json", "genome: not valid JSON"),
    ],
)
def test_bad_input_names_the_path_and_the_rule(text: str, message: str) -> None:
    with pytest.raises(GenomeError) as caught:
        robot.loads(text)
    assert str(caught.value).startswith(message)


def test_two_modules_in_one_cell_are_accepted_and_the_body_skips_one() -> None:
    # front brick, its left child (cell (1, 1, 0)) and a sides brick whose right child turns
    # toward the front: sides brick at (0, 1, 0), its right face points to (1, 1, 0).
    genome = Genome(
        core=Core(front=Brick(left=Brick()), sides=Brick(right=Brick())),
    )
    assert robot.loads(robot.dumps(genome)) == genome
    assert [u.path for u in robot.develop(genome).unbuilt] == ["core.sides.right"]


def test_a_genome_over_the_builders_cap_is_accepted() -> None:
    chain: Brick | None = None
    for _ in range(11):
        chain = Brick(front=chain)
    genome = Genome(core=Core(sides=chain))  # 1 + 2 * 11 = 23 modules
    assert robot.loads(robot.dumps(genome)) == genome
    assert robot.develop(genome).size == 21


CANONICAL = (
    '{"format": "robofarm.genome/1", "mirror_phase": "same", "core": {"front": null, '
    '"back": null, "sides": {"module": "hinge", "rotation": 0, "amplitude": 0.6, '
    '"phase": 0.25, "front": {"module": "brick", "rotation": 90, "front": null, '
    '"left": null, "right": null, "up": null, "down": null}}}}'
)


def test_the_output_of_a_genome_is_unchanged() -> None:
    # Stored genomes are compared as text (runs, the database): the format's output is fixed.
    assert robot.dumps(robot.loads(EXAMPLE)) == CANONICAL


@settings(max_examples=200, deadline=None)
@given(genomes)
def test_every_genome_round_trips(genome: Genome) -> None:
    text = robot.dumps(genome)
    assert robot.loads(text) == genome
    assert robot.dumps(robot.loads(text)) == text
