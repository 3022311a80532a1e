"""``robofarm report``'s Table 1 on a real tiny study whose post-hoc job results are set
by hand: each condition's mean and standard deviation of the population's best before and
after, the difference between the conditions, the per-run CSV; a job not finished is left
out, and a report without post-hoc jobs has no Table 1."""

from __future__ import annotations

import csv
import io
import shutil
import statistics
from pathlib import Path

import pytest

from robofarm import db
from robofarm.analysis import write_report
from robofarm.cli import main
from robofarm.experiments.posthoc import PosthocRequest, create_posthoc, plan_posthoc
from tests.analysis.conftest import LABELS, sessions_for


def _result(fitness: float) -> db.RobotResult:
    return db.RobotResult(
        fitness=fitness,
        learned_params=[],
        evaluations=1,
        unstable_samples=0,
        samples=[([], fitness)],
        simulation_seconds=0.0,
        optimizer_seconds=0.0,
        wall_seconds=0.0,
    )


def _job(
    sessions: db.SessionFactory, runs: tuple[int, ...], after: list[float], *, end: bool
) -> int:
    with sessions() as session:
        plan = plan_posthoc(session, PosthocRequest(runs=runs, samples=1))
    job_id = create_posthoc(sessions, plan)
    with sessions() as session:
        db.record_job_results(session, job_id, list(enumerate(_result(f) for f in after)))
        if end:
            db.set_job_status(session, job_id, "finished")
        session.commit()
    return job_id


def _best_before(sessions: db.SessionFactory, run_id: int) -> float:
    with sessions() as session:
        run = db.get_run(session, run_id)
        assert run is not None
        return max(r.fitness or 0.0 for r in db.population(session, run_id, run.generation))


def test_table1_matches_hand_computed_values(
    study_url: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "study.sqlite"
    shutil.copyfile(study_url.removeprefix("sqlite:///"), path)
    url = f"sqlite:///{path}"
    sessions, engine = sessions_for(url)
    try:
        # Runs 1, 2: the first condition; 3, 4: the second; 4 robots each, by rank.
        _job(sessions, (1, 2, 3, 4), [10.0 + k for k in range(16)], end=True)
        _job(sessions, (1,), [99.0] * 4, end=False)  # not finished: left out
        before = {run: _best_before(sessions, run) for run in (1, 2, 3, 4)}
    finally:
        engine.dispose()
    written = write_report(url=url, out=tmp_path / "report", robots=False)
    summary = (written.out / "summary.md").read_text()
    rows = list(csv.DictReader(io.StringIO((written.out / "posthoc.csv").read_text())))

    after = {1: 13.0, 2: 17.0, 3: 21.0, 4: 25.0}  # each run's best of its 4 tasks
    assert [(int(r["run_id"]), float(r["before"]), float(r["after"])) for r in rows] == [
        (run, before[run], after[run]) for run in (1, 2, 3, 4)
    ]
    assert [r["condition"] for r in rows] == [LABELS[0]] * 2 + [LABELS[1]] * 2
    first_before = [before[1], before[2]]
    second_before = [before[3], before[4]]
    line = next(x for x in summary.splitlines() if x.startswith(f"| {LABELS[0]} | 2 (1, 2)"))
    assert (
        f"| {statistics.mean(first_before):.4g} ± {statistics.stdev(first_before):.4g} "
        f"| 15 ± {statistics.stdev([13.0, 17.0]):.4g} |"
    ) in line
    gap = statistics.mean(first_before) - statistics.mean(second_before)
    assert f"| {LABELS[0]} | {LABELS[1]} | {gap:.4g} | -8 |" in summary
    assert "## Post-hoc learning (the paper's Table 1)" in summary
    assert main(["report", "--db", url, "--out", str(tmp_path / "cli")]) == 0
    said = capsys.readouterr().out
    assert ", 6 SVG figures " in said and "Table 1 (post-hoc learning)" in said


def test_no_posthoc_job_no_table(study_url: str, tmp_path: Path) -> None:
    written = write_report(url=study_url, out=tmp_path / "report", robots=False)
    assert "Table 1" not in (written.out / "summary.md").read_text()
    assert not (written.out / "posthoc.csv").exists()
