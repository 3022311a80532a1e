"""The paper's size rule: genome size counts the core and the mirrored pair twice."""

import pytest

from robofarm.robot import size
from robofarm.robot.genome import Brick, Core, Genome, Hinge


def test_genome_size_counts_the_core_and_sides_twice() -> None:
    genome = Genome(core=Core(front=Brick(up=Hinge()), back=Hinge(), sides=Brick(left=Hinge())))
    assert size.genome_size(genome) == 1 + 2 + 1 + 2 * 2 == 8
    assert size.genome_hinge_count(genome) == 1 + 1 + 2 == 4
    assert size.genome_size(Genome()) == 1 and size.genome_hinge_count(Genome()) == 0


def test_the_papers_limits() -> None:
    assert size.PAPER_MAX_MODULES == 20
    assert size.GENOME_SIZE_LIMIT == size.add_size_limit(20) == 21  # size < 20 * 1.1 == 22.0
    assert size.MAX_BUILT_MODULES == 21  # len(grid) > 20 stops the builder
    assert size.INITIAL_SIZE_RANGE == (15, 19)  # rng.integers(15, 20)


@pytest.mark.parametrize("m", [1, 2, 5, 10, 13, 20, 25, 30, 100])
def test_add_size_limit_is_the_largest_size_the_papers_comparison_keeps(m: int) -> None:
    limit = size.add_size_limit(m)
    assert limit < m * 1.1 <= limit + 1


def test_add_size_limit_follows_the_float_product_like_the_paper() -> None:
    assert size.add_size_limit(100) == 110  # 100 * 1.1 == 110.00000000000001 lets 110 through
    assert size.add_size_limit(10) == 10  # 10 * 1.1 == 11.0 does not let 11 through


def test_add_size_limit_names_its_argument() -> None:
    with pytest.raises(ValueError, match="max_number_of_modules: must be at least 1"):
        size.add_size_limit(0)
