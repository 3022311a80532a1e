"""Experiment tooling over a robofarm database: conditions, statistics, figures, reports.

After a study (the paper's is 2 survivor selections x learning on/off x 12 seeds) the
questions are always the same: which conditions were run, how their repetitions compare
over generations and over function evaluations, and whether the differences at the end
are significant. This package answers them from the database alone; ``robofarm report``
writes the answers to a directory.

Modules, one concept each: ``load`` (runs and their curves from the database, ``--runs``
ids), ``frames`` (the database as tidy pandas frames, ``robofarm.analysis.load(url)``, for
analyses of one's own; the analysis extra, ``pip install -c requirements.lock -e
'.[analysis]'``), ``conditions`` (grouping runs
by the config keys that vary), ``stats`` (means, confidence intervals, interpolation onto
evaluation counts), ``compare`` (Mann-Whitney U and Vargha-Delaney A12 at the end),
``figures`` (the paper's curves, an SVG each), ``plots`` (its four panels, and how every
figure is written), ``table`` (``generations.csv``), ``summary`` (``summary.md``),
``report`` (writing it all).

``robofarm.analysis.load`` is the function (``frames.load``), which hides the module of
the same name as an attribute; ``from robofarm.analysis.load import ...`` still reaches
the module, and is how this package's modules import it.
"""

from robofarm.analysis.compare import (
    AXES,
    Axis,
    Comparison,
    a12,
    common_end,
    compare_conditions,
    effect_magnitude,
    mann_whitney,
)
from robofarm.analysis.conditions import (
    Condition,
    config_order,
    flatten_config,
    format_value,
    group_conditions,
    shared_config,
    varying_keys,
)
from robofarm.analysis.figures import FIGURES, Figure
from robofarm.analysis.frames import Frames, load
from robofarm.analysis.load import (
    METRICS,
    Dataset,
    RunData,
    format_run_ids,
    load_dataset,
    load_runs,
    parse_run_ids,
    run_data,
)
from robofarm.analysis.report import (
    DEFAULT_OUT,
    REPORT_FILES,
    WrittenReport,
    build_report,
    write_report,
)
from robofarm.analysis.stats import (
    CONFIDENCE,
    Band,
    Estimate,
    evaluation_grid,
    interpolate,
    mean_ci,
    over_evaluations,
    over_generations,
    value_at_evaluations,
    value_at_generation,
)
from robofarm.analysis.table import generations_csv

__all__ = [
    "AXES",
    "CONFIDENCE",
    "DEFAULT_OUT",
    "FIGURES",
    "METRICS",
    "REPORT_FILES",
    "Axis",
    "Band",
    "Comparison",
    "Condition",
    "Dataset",
    "Estimate",
    "Figure",
    "Frames",
    "RunData",
    "WrittenReport",
    "a12",
    "build_report",
    "common_end",
    "compare_conditions",
    "config_order",
    "effect_magnitude",
    "evaluation_grid",
    "flatten_config",
    "format_run_ids",
    "format_value",
    "generations_csv",
    "group_conditions",
    "interpolate",
    "load",
    "load_dataset",
    "load_runs",
    "mann_whitney",
    "mean_ci",
    "over_evaluations",
    "over_generations",
    "parse_run_ids",
    "run_data",
    "shared_config",
    "value_at_evaluations",
    "value_at_generation",
    "varying_keys",
    "write_report",
]
