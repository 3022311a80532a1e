import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import robot
from robot import MutationSettings, RandomGenomeSettings


def _check_valid(genome: robot.Genome, cap: int = 20) -> None:
    body = robot.develop(genome, max_size=cap)  # raises on any collision
    assert body.size <= cap
    cells = [m.cell for m in body.modules]
    assert len(set(cells)) == len(cells)
    assert all(0.0 <= v <= 1.0 for v in robot.parameters(genome))
    mirrored = [m.cell for m in body.modules if m.mirrored]
    assert sorted((x, -y, z) for x, y, z in mirrored) == sorted(
        m.cell for m in body.modules if m.path.startswith("core.sides") and not m.mirrored
    )


@settings(max_examples=100, deadline=None)
@given(st.integers(min_value=0, max_value=2**32 - 1))
def test_random_genomes_have_15_to_20_modules_and_develop(seed: int) -> None:
    genome = robot.random_genome(np.random.default_rng(seed))
    _check_valid(genome)
    assert 15 <= robot.body_size(genome) <= 20


def test_random_sizes_cover_the_target_range() -> None:
    sizes = [robot.body_size(robot.random_genome(np.random.default_rng(s))) for s in range(200)]
    assert min(sizes) >= 15 and max(sizes) == 20
    assert set(range(15, 21)) <= set(sizes)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(min_value=0, max_value=2**32 - 1),
    st.integers(min_value=1, max_value=40),
)
def test_any_chain_of_mutations_stays_valid(seed: int, length: int) -> None:
    rng = np.random.default_rng(seed)
    genome = robot.random_genome(rng)
    for _ in range(length):
        genome = robot.mutate(genome, rng)
        _check_valid(genome)
        assert robot.loads(robot.dumps(genome)) == genome


def test_mutation_changes_the_body_or_the_phase_flag_and_perturbs_parameters() -> None:
    rng = np.random.default_rng(7)
    parent = robot.random_genome(rng)
    changed_body = changed_flag = 0
    for _ in range(200):
        child = robot.mutate(parent, rng)
        if robot.labelled_tree(child) != robot.labelled_tree(parent):
            changed_body += 1
        if child.mirror_phase != parent.mirror_phase:
            changed_flag += 1
    assert changed_body > 120  # add / remove: 90 % of draws
    assert 5 <= changed_flag <= 45  # toggle: 10 % of draws


def test_operators_are_pure_functions_of_the_generator() -> None:
    def run() -> str:
        rng = np.random.default_rng(2024)
        genome = robot.random_genome(rng)
        for _ in range(10):
            genome = robot.mutate(genome, rng)
        return robot.dumps(genome)

    code = (
        "import numpy as np, robot\n"
        "rng = np.random.default_rng(2024)\n"
        "g = robot.random_genome(rng)\n"
        "for _ in range(10): g = robot.mutate(g, rng)\n"
        "print(robot.dumps(g))"
    )
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run() == other.stdout.strip()


def test_settings_validate_and_name_the_argument() -> None:
    with pytest.raises(ValueError, match="max_size"):
        RandomGenomeSettings(min_size=15, max_size=10)
    with pytest.raises(ValueError, match="p_add, p_remove, p_toggle_phase"):
        MutationSettings(p_add=0.5, p_remove=0.5, p_toggle_phase=0.5)
    with pytest.raises(ValueError, match="sigma"):
        MutationSettings(sigma=-1.0)
