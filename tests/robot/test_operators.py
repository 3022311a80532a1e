import subprocess
import sys
from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robofarm import robot
from robofarm.robot import Brick, Core, Genome, Hinge, MutationSettings, RandomGenomeSettings

seeds = st.integers(min_value=0, max_value=2**32 - 1)


def _nodes(genome: Genome) -> int:
    """Genotype nodes, the core left out and the mirrored pair once (``get_amount_nodes``)."""
    return sum(1 for path, _ in robot.walk(genome) if path)


def _chain(length: int) -> Brick | None:
    chain: Brick | None = None
    for _ in range(length):
        chain = Brick(front=chain)
    return chain


def _check_develops(genome: Genome) -> None:
    body = robot.develop(genome)
    cells = [m.cell for m in body.modules]
    assert len(set(cells)) == len(cells)
    assert body.size <= robot.MAX_BUILT_MODULES
    assert body.size + len(body.unbuilt) == robot.genome_size(genome)
    assert all(0.0 <= v <= 1.0 for v in robot.parameters(genome))


@settings(max_examples=150, deadline=None)
@given(seeds)
def test_random_genomes_obey_the_size_rule_and_develop(seed: int) -> None:
    genome = robot.random_genome(np.random.default_rng(seed))
    _check_develops(genome)
    # a target in 15..19, overshot by one when the last module went into sides
    assert 15 <= robot.genome_size(genome) <= 20
    assert robot.loads(robot.dumps(genome)) == genome


@settings(max_examples=150, deadline=None)
@given(seeds, st.integers(min_value=1, max_value=30))
def test_a_random_genome_stops_at_its_target_or_one_above(seed: int, target: int) -> None:
    chosen = RandomGenomeSettings(min_size=target, max_size=target)
    genome = robot.random_genome(np.random.default_rng(seed), chosen)
    size = robot.genome_size(genome)
    assert size in (target, target + 1)
    if size == target + 1:
        assert genome.core.sides is not None  # only a mirrored module adds two


def test_random_genomes_look_like_the_papers() -> None:
    # The paper's initialize_body over 4000 seeds: sizes 15..20 (20 for 4 %), 8.2 hinges,
    # and 36 % of genomes hold a module the builder does not build (measured in its venv).
    genomes = [robot.random_genome(np.random.default_rng(s)) for s in range(400)]
    sizes = Counter(robot.genome_size(g) for g in genomes)
    assert set(sizes) == set(range(15, 21))
    assert sizes[20] < sizes[19]
    hinge_share = sum(len(robot.hinges(g)) for g in genomes) / sum(_nodes(g) for g in genomes)
    assert 0.45 < hinge_share < 0.55
    with_unbuilt = sum(bool(robot.develop(g).unbuilt) for g in genomes) / len(genomes)
    assert 0.25 < with_unbuilt < 0.48
    flags = Counter(g.mirror_phase for g in genomes)
    assert flags["same"] > 150 and flags["opposite"] > 150


@settings(max_examples=60, deadline=None)
@given(seeds, st.integers(min_value=1, max_value=40))
def test_any_chain_of_mutations_develops_and_additions_keep_the_size_rule(
    seed: int, length: int
) -> None:
    rng = np.random.default_rng(seed)
    genome = robot.random_genome(rng)
    for _ in range(length):
        child = robot.mutate(genome, rng)
        _check_develops(child)
        if _nodes(child) > _nodes(genome):  # an addition: only they are checked by the rule
            assert robot.genome_size(child) <= robot.GENOME_SIZE_LIMIT
        assert robot.loads(robot.dumps(child)) == child
        genome = child


def test_each_operator_alone() -> None:
    rng = np.random.default_rng(11)
    parent = robot.random_genome(rng)
    only = {
        "add": MutationSettings(sigma=0.0, p_add=1.0, p_remove=0.0, p_toggle_phase=0.0),
        "remove": MutationSettings(sigma=0.0, p_add=0.0, p_remove=1.0, p_toggle_phase=0.0),
        "toggle": MutationSettings(sigma=0.0, p_add=0.0, p_remove=0.0, p_toggle_phase=1.0),
    }
    for _ in range(50):
        added = robot.mutate(parent, rng, only["add"])
        assert 1 <= _nodes(added) - _nodes(parent) <= 3
        assert robot.genome_size(added) <= 21 and added.mirror_phase == parent.mirror_phase
        removed = robot.mutate(parent, rng, only["remove"])
        assert _nodes(parent) - _nodes(removed) >= 1
        toggled = robot.mutate(parent, rng, only["toggle"])
        assert toggled.core == parent.core and toggled.mirror_phase != parent.mirror_phase
    one = MutationSettings(sigma=0.0, p_add=1.0, p_remove=0.0, p_toggle_phase=0.0, max_changed=1)
    assert _nodes(robot.mutate(parent, rng, one)) == _nodes(parent) + 1


def test_operator_probabilities_are_45_45_10() -> None:
    # A small robot, so that no addition breaks the size rule and is drawn again.
    parent = Genome(core=Core(front=Brick(left=Hinge()), back=Hinge()))
    rng = np.random.default_rng(5)
    outcome: Counter[str] = Counter()
    for _ in range(4000):
        child = robot.mutate(parent, rng, MutationSettings(sigma=0.0))
        if child.mirror_phase != parent.mirror_phase:
            outcome["toggle"] += 1
        elif _nodes(child) > _nodes(parent):
            outcome["add"] += 1
        else:
            outcome["remove"] += 1
    assert abs(outcome["add"] / 4000 - 0.45) < 0.03
    assert abs(outcome["remove"] / 4000 - 0.45) < 0.03
    assert abs(outcome["toggle"] / 4000 - 0.10) < 0.02


def test_an_addition_over_the_limit_is_drawn_again() -> None:
    full = Genome(core=Core(front=_chain(20)))  # size 21: any addition breaks the rule
    rng = np.random.default_rng(0)
    for _ in range(100):
        child = robot.mutate(full, rng, MutationSettings(sigma=0.0))
        assert _nodes(child) <= 20  # removed or toggled, never grown
    stuck = MutationSettings(sigma=0.0, p_add=1.0, p_remove=0.0, p_toggle_phase=0.0, max_tries=5)
    assert robot.mutate(full, rng, stuck) == full


def test_a_genome_above_the_limit_can_only_shrink_or_toggle() -> None:
    # Size 30, reachable by a removal that moves a subtree into sides (test_edits.py).
    big = Genome(core=Core(back=_chain(9), sides=_chain(10)))
    rng = np.random.default_rng(1)
    for _ in range(100):
        child = robot.mutate(big, rng)
        assert _nodes(child) <= _nodes(big)
        _check_develops(child)


def test_parameter_noise_is_gaussian_sigma_and_clipped() -> None:
    parent = Genome(
        core=Core(front=Hinge(amplitude=0.5, phase=0.5), back=Hinge(amplitude=1.0, phase=0.0))
    )
    toggle = MutationSettings(p_add=0.0, p_remove=0.0, p_toggle_phase=1.0)
    rng = np.random.default_rng(3)
    steps: list[float] = []
    for _ in range(2000):
        child = robot.mutate(parent, rng, toggle)
        values = robot.parameters(child)
        steps.extend((values[0] - 0.5, values[1] - 0.5))
        assert values[2] <= 1.0 and values[3] >= 0.0
    assert abs(float(np.std(steps)) - 0.1) < 0.005
    assert abs(float(np.mean(steps))) < 0.005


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


def test_operators_leave_numpys_global_generator_alone() -> None:
    np.random.seed(99)
    before = np.random.get_state()[1].copy()  # type: ignore[index]
    rng = np.random.default_rng(4)
    genome = robot.random_genome(rng)
    for _ in range(20):
        genome = robot.mutate(genome, rng)
    assert (np.random.get_state()[1] == before).all()  # type: ignore[index]


def test_settings_validate_and_name_the_argument() -> None:
    with pytest.raises(ValueError, match="max_size"):
        RandomGenomeSettings(min_size=15, max_size=10)
    with pytest.raises(ValueError, match="min_size"):
        RandomGenomeSettings(min_size=0)
    with pytest.raises(ValueError, match="p_add, p_remove, p_toggle_phase"):
        MutationSettings(p_add=0.5, p_remove=0.5, p_toggle_phase=0.5)
    with pytest.raises(ValueError, match="sigma"):
        MutationSettings(sigma=-1.0)
    with pytest.raises(ValueError, match="max_size"):
        MutationSettings(max_size=0)


def test_defaults_are_the_papers() -> None:
    assert (RandomGenomeSettings().min_size, RandomGenomeSettings().max_size) == (15, 19)
    m = MutationSettings()
    assert (m.sigma, m.p_add, m.p_remove, m.p_toggle_phase) == (0.1, 0.45, 0.45, 0.10)
    assert (m.max_changed, m.max_size) == (3, 21)
