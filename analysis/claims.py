"""The paper's findings as tests a study's database can answer (``robofarm report
--reproduction``).

Each claim of the paper's Results and Discussion is written here once, in the paper's
words, with the comparisons that test it: which metric, on which axis (over generations or
over function evaluations), between which two arms of the 2 x 2 design, and what the paper
found (one arm higher, lower, or no significant difference). ``analysis.reproduction``
runs them on the runs and says, claim by claim, whether a study reproduces them.

An arm is a survivor selection and whether robots learn; a run learns when its
``learning_budget`` is above 1 (1 sample is the inherited controller only, the paper's
evolution-only condition). Performance is the best fitness so far and diversity the
paper's own top-down tree edit distance (``diversity_paper``), as the paper's figures plot
them; over generations both are read at the last generation the learning runs reach (the
paper's 166th), over function evaluations at the last count every run of both arms reaches.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Literal

from robofarm.analysis.compare import Axis

__all__ = [
    "CLAIMS",
    "Arm",
    "Claim",
    "ClaimTest",
    "Expectation",
]

Expectation = Literal["greater", "less", "none", "greater-not-significant"]
"""What the paper found for ``first`` against ``second``: significantly greater or less,
no significant difference, or greater without significance (claim 3's wording)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Arm:
    """One of the design's four conditions."""

    selection: Literal["elitist", "generational"]
    learning: bool

    @property
    def label(self) -> str:
        return f"{self.selection}, {'learning' if self.learning else 'evolution only'}"


ELITIST_LEARNING: Final = Arm(selection="elitist", learning=True)
ELITIST_EVOLUTION: Final = Arm(selection="elitist", learning=False)
GENERATIONAL_LEARNING: Final = Arm(selection="generational", learning=True)
GENERATIONAL_EVOLUTION: Final = Arm(selection="generational", learning=False)


@dataclass(frozen=True, slots=True, kw_only=True)
class ClaimTest:
    """``metric`` of ``first`` against ``second`` on ``axis``, and what the paper found.

    ``metric`` is a per-generation metric of ``analysis.load`` (``best_so_far``,
    ``diversity_paper``), or for the post-hoc claim ``posthoc_gain`` (a run's population
    best after the post-hoc phase minus before), ``posthoc_after`` (after) and ``best``
    (the population's best at the post-hoc generation, for the arms that learned during
    evolution)."""

    metric: str
    axis: Axis
    first: Arm
    second: Arm
    expect: Expectation
    paper: str
    """The paper's figure for this comparison (``p < 0.001``), or its numbers."""
    second_metric: str | None = None
    """The metric read from ``second`` when it differs from ``first``'s (post-hoc)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Claim:
    number: int
    statement: str
    comparisons: tuple[ClaimTest, ...] = ()
    kind: Literal["comparisons", "budget", "phase"] = "comparisons"


def _c(
    metric: str,
    axis: Axis,
    first: Arm,
    second: Arm,
    expect: Expectation,
    paper: str,
    second_metric: str | None = None,
) -> ClaimTest:
    return ClaimTest(
        metric=metric,
        axis=axis,
        first=first,
        second=second,
        expect=expect,
        paper=paper,
        second_metric=second_metric,
    )


_PERF: Final = "best_so_far"
_DIV: Final = "diversity_paper"
_FE: Final[Axis] = "evaluations"
_GEN: Final[Axis] = "generation"

CLAIMS: Final = (
    Claim(
        number=1,
        statement="Over function evaluations, evolution only with elitist selection has poor "
        "diversity, and generational replacement keeps diversity high (p < 0.001, with and "
        "without learning).",
        comparisons=(
            _c(_DIV, _FE, GENERATIONAL_EVOLUTION, ELITIST_EVOLUTION, "greater", "p < 0.001"),
            _c(_DIV, _FE, GENERATIONAL_LEARNING, ELITIST_LEARNING, "greater", "p < 0.001"),
        ),
    ),
    Claim(
        number=2,
        statement="Over function evaluations, learning increases the elitist population's "
        "diversity (p < 0.05) while keeping the same performance as evolution only "
        "(p > 0.05).",
        comparisons=(
            _c(_DIV, _FE, ELITIST_LEARNING, ELITIST_EVOLUTION, "greater", "p < 0.05"),
            _c(_PERF, _FE, ELITIST_LEARNING, ELITIST_EVOLUTION, "none", "p > 0.05"),
        ),
    ),
    Claim(
        number=3,
        statement="Over function evaluations, generational replacement with learning performs "
        "better than generational evolution only, not significantly (p > 0.05).",
        comparisons=(
            _c(
                _PERF,
                _FE,
                GENERATIONAL_LEARNING,
                GENERATIONAL_EVOLUTION,
                "greater-not-significant",
                "p > 0.05",
            ),
        ),
    ),
    Claim(
        number=4,
        statement="Over generations, evolution with learning performs significantly better "
        "than without (p < 0.001, both selections).",
        comparisons=(
            _c(_PERF, _GEN, ELITIST_LEARNING, ELITIST_EVOLUTION, "greater", "p < 0.001"),
            _c(_PERF, _GEN, GENERATIONAL_LEARNING, GENERATIONAL_EVOLUTION, "greater", "p < 0.001"),
        ),
    ),
    Claim(
        number=5,
        statement="Over generations, elitist selection beats generational replacement with "
        "learning (p < 0.05); the difference is not significant for evolution only "
        "(p > 0.5).",
        comparisons=(
            _c(_PERF, _GEN, ELITIST_LEARNING, GENERATIONAL_LEARNING, "greater", "p < 0.05"),
            _c(_PERF, _GEN, ELITIST_EVOLUTION, GENERATIONAL_EVOLUTION, "none", "p > 0.5"),
        ),
    ),
    Claim(
        number=6,
        statement="Over generations, generational replacement keeps more diversity with "
        "learning (p < 0.001; not significant for evolution only, p > 0.05), and the elitist "
        "diversity with learning is lower than without (p < 0.005).",
        comparisons=(
            _c(_DIV, _GEN, GENERATIONAL_LEARNING, ELITIST_LEARNING, "greater", "p < 0.001"),
            _c(_DIV, _GEN, GENERATIONAL_EVOLUTION, ELITIST_EVOLUTION, "none", "p > 0.05"),
            _c(_DIV, _GEN, ELITIST_LEARNING, ELITIST_EVOLUTION, "less", "p < 0.005"),
        ),
    ),
    Claim(
        number=7,
        statement="Table 1: a post-hoc learning phase (500 samples) on the population of the "
        "last generation that learning reaches raises elitist evolution only much more than "
        "generational (+2.29 against +0.92), and does not catch up with evolution with "
        "learning (given the same phase).",
        comparisons=(
            _c(
                "posthoc_gain",
                _GEN,
                ELITIST_EVOLUTION,
                GENERATIONAL_EVOLUTION,
                "greater",
                "+2.29 against +0.92",
            ),
            _c(
                "posthoc_after",
                _GEN,
                ELITIST_EVOLUTION,
                ELITIST_LEARNING,
                "less",
                "3.96 apart before, 1.67 after",
            ),
            _c(
                "posthoc_after",
                _GEN,
                GENERATIONAL_EVOLUTION,
                GENERATIONAL_LEARNING,
                "less",
                "lower after the phase",
            ),
        ),
    ),
    Claim(
        number=8,
        statement="The budget figure: after 30 samples about 50 % of a robot's potential is "
        "reached.",
        kind="budget",
    ),
    Claim(
        number=9,
        statement="The best robots of every run have the same phase on their mirrored joints.",
        kind="phase",
    ),
)
"""The paper's claims, in the order of its Results and Discussion."""
