"""The fidelity bench: the literal rule, and its average over start offsets."""

from __future__ import annotations

import pytest

from robofarm.bench.fidelity import SHIFT, measure, offsets


def test_offsets_alternate_around_the_start() -> None:
    assert offsets(1) == [0.0]
    assert offsets(4) == [0.0, SHIFT, -SHIFT, 2 * SHIFT]


@pytest.mark.slow
def test_more_realisations_add_averages_without_changing_the_literal_figures() -> None:
    one = measure(robots=6, seed=3, duration=0.5, processes=1)
    three = measure(robots=6, seed=3, duration=0.5, processes=1, realisations=3)
    assert three["rho_paper_vs_paper_shifted_1mm"] == one["rho_paper_vs_paper_shifted_1mm"]
    rows_one, rows_three = one["candidates"], three["candidates"]
    assert isinstance(rows_one, list) and isinstance(rows_three, list)
    assert rows_three[0]["rho_vs_paper"] == rows_one[0]["rho_vs_paper"]
    assert "mean_rho_vs_paper" not in rows_one[0]
    mean_floor = three["mean_rho_paper_vs_paper"]
    assert isinstance(mean_floor, float) and -1.0 <= mean_floor <= 1.0
    assert -1.0 <= rows_three[0]["mean_rho_vs_paper"] <= 1.0
    assert rows_three[0]["meets_mean_floor"] == (rows_three[0]["mean_rho_vs_paper"] >= mean_floor)


def test_realisations_must_be_positive() -> None:
    with pytest.raises(ValueError, match=r"^realisations: must be >= 1"):
        measure(robots=3, realisations=0)
