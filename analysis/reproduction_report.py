"""``robofarm report --reproduction``: docs/reproduction.md and its figures, from a study's
database.

Everything is read and drawn in memory first; then ``reproduction.md`` and the PNGs under
``reproduction/`` are written, each whole or not at all. Files of that name already there
are replaced only with ``force``, and nothing else in the directory is touched.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from matplotlib.figure import Figure
from sqlalchemy import URL

from robofarm.analysis.budget import budget_figure
from robofarm.analysis.conditions import group_conditions
from robofarm.analysis.load import load_dataset
from robofarm.analysis.plots import figure_bytes, paper_figure, readable_label
from robofarm.analysis.posthoc import ConditionPosthoc, posthoc_table, table1_markdown
from robofarm.analysis.report import read_beside, write_whole
from robofarm.analysis.reproduction import reproduce, verdict_counts
from robofarm.analysis.reproduction_text import FIGURE_FILES, reproduction_markdown

__all__ = ["REPRODUCTION_FILE", "WrittenReproduction", "build_reproduction", "write_reproduction"]

REPRODUCTION_FILE: Final = "reproduction.md"


@dataclass(frozen=True, slots=True, kw_only=True)
class WrittenReproduction:
    out: Path
    files: tuple[Path, ...]
    verdicts: dict[str, int]


def posthoc_figure(table: Sequence[ConditionPosthoc]) -> Figure:
    """Table 1 drawn: each condition's population best before and after the post-hoc
    phase, mean over runs ± one standard deviation."""
    figure = Figure(figsize=(7, 4), layout="constrained")
    ax = figure.subplots()
    width = 0.38
    for offset, side, colour in (
        (-width / 2, "before", "#0072B2"),
        (width / 2, "after", "#D55E00"),
    ):
        means = [getattr(c, side)[0] for c in table]
        sds = [getattr(c, side)[1] for c in table]
        positions = [i + offset for i in range(len(table))]
        ax.bar(positions, means, width, yerr=sds, capsize=3, color=colour, label=side)
    ax.set_xticks(range(len(table)), [c.label for c in table], fontsize=8)
    ax.set_ylabel("population's best fitness (m)")
    ax.set_title("Post-hoc learning (the paper's Table 1): before and after", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", linewidth=0.3)
    return figure


def build_reproduction(
    url: str | URL | None, *, study_id: int, commands: Sequence[str]
) -> tuple[dict[str, str | bytes], dict[str, int]]:
    """Every file's content by its path under ``--out``, and the verdicts' counts."""
    dataset = load_dataset(url, study_id=study_id)
    runs = dataset.runs
    ids = [run.id for run in runs]
    beside = read_beside(url, ids, phases=True)
    posthoc, budget, stacks = beside.posthoc, beside.budget, beside.stacks
    results = reproduce(runs, posthoc=posthoc, budget=budget, phases=beside.phases)
    conditions = group_conditions(runs, by=dataset.factors)
    readable = {c.label: readable_label(c) for c in conditions}
    table = [
        ConditionPosthoc(label=readable[c.label], runs=c.runs)
        for c in posthoc_table(conditions, posthoc)
    ]
    table1 = "\n".join(
        line for line in table1_markdown(table).splitlines() if not line.startswith("Per run:")
    )
    text = reproduction_markdown(
        results,
        runs=runs,
        study=f"{study_id}",
        source=dataset.source,
        posthoc=posthoc,
        budget=budget,
        stacks=stacks,
        commands=commands,
        table1=table1,
    )
    files: dict[str, str | bytes] = {
        REPRODUCTION_FILE: text,
        FIGURE_FILES["figure"]: figure_bytes(paper_figure(conditions), "png"),
    }
    if table:
        files[FIGURE_FILES["posthoc"]] = figure_bytes(posthoc_figure(table), "png")
    if budget is not None:
        files[FIGURE_FILES["budget"]] = figure_bytes(budget_figure(budget), "png")
    return files, verdict_counts(results)


def write_reproduction(
    *,
    url: str | URL | None,
    study_id: int,
    out: Path | str,
    force: bool = False,
    commands: Sequence[str] = (),
) -> WrittenReproduction:
    """Write ``reproduction.md`` and its figures into ``out``; a ``ValueError`` naming
    ``--out`` (a file of ours already there without ``force``), ``--db`` or ``--study``
    before anything is written."""
    target = Path(out)
    if target.exists() and not target.is_dir():
        raise ValueError(f"--out: {target}: exists and is not a directory")
    existing = [
        name for name in (REPRODUCTION_FILE, *FIGURE_FILES.values()) if (target / name).exists()
    ]
    if existing and not force:
        raise ValueError(
            f"--out: {target / existing[0]} exists (--force writes the reproduction's own "
            "files over; nothing else there is touched)"
        )
    files, counts = build_reproduction(url, study_id=study_id, commands=commands)
    written = []
    for name, content in files.items():
        path = target / name
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise ValueError(f"--out: {path.parent}: cannot create ({error.strerror})") from None
        write_whole(path, content)
        written.append(path)
    for name in FIGURE_FILES.values():
        if name not in files:
            (target / name).unlink(missing_ok=True)  # ours, from an earlier study: stale
    return WrittenReproduction(out=target, files=tuple(written), verdicts=counts)
