"""``robofarm budget-study`` on tiny jobs: the plan's groups, genomes and first samples; the
cost told first and --yes above the threshold; bad flags one line, exit 2; a budget job
that crashes mid-way resumes to the database of one never interrupted, each task stopped
by its patience; and ``robofarm report`` draws the study."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robofarm import db, robot
from robofarm.analysis import write_report
from robofarm.coordinator.dispatch import LocalDispatcher
from robofarm.coordinator.jobs import JobCoordinator, task_requests
from robofarm.coordinator.seeds import job_learning_seed, job_task_generator
from robofarm.experiments.budget import BudgetRequest, create_budget, plan_budget
from tests.conftest import Crash, CrashingDispatcher, run_cli
from tests.coordinator.job_helpers import dump_job, finished_run, sessions_at

TINY_STUDY = {"max_samples": 4, "patience": 2}


def _jobs(sessions: db.SessionFactory) -> int:
    with sessions() as session:
        return len(db.list_jobs(session))


def test_the_plan_lays_out_the_three_groups(sqlite_url: str) -> None:
    sessions = sessions_at(sqlite_url)
    run_id = finished_run(sessions)
    request = BudgetRequest(random=2, from_run=run_id, evolved=2, seed=9, **TINY_STUDY)
    with sessions() as session:
        plan = plan_budget(session, request)
        again = plan_budget(session, request)
        run = db.get_run(session, run_id)
        assert run is not None
        best = db.population(session, run_id, run.generation)[:2]
    assert plan.tasks == again.tasks  # drawn from the seed only
    groups = plan.config["groups"]
    assert groups == ["random"] * 2 + ["evolved-own-first"] * 2 + ["evolved-random-first"] * 2
    assert plan.config | {"groups": None} == {
        "max_samples": 4,
        "patience": 2,
        "physics": "fast",
        "terrain": "rough",
        "duration": 1.0,
        "groups": None,
        "runs": [run_id],
    }
    assert [t.seed for t in plan.tasks] == [job_learning_seed(9, i) for i in range(6)]
    assert {t.budget for t in plan.tasks} == {4} and plan.evaluations == 24
    for i in range(2):
        drawn = robot.random_genome(job_task_generator(9, i), robot.RandomGenomeSettings())
        assert plan.tasks[i].genome == robot.dumps(drawn) and plan.tasks[i].x0 is None
    for own, other, row in zip(plan.tasks[2:4], plan.tasks[4:], best, strict=True):
        assert own.genome == other.genome == row.genome
        assert own.source_robot_id == other.source_robot_id == row.robot_id
        assert own.x0 == row.learned_params
        size = len(robot.parameters(robot.loads(row.genome)))
        expected = tuple(job_task_generator(9, other.idx).random(size).tolist())
        assert other.x0 == expected and other.x0 != own.x0


def test_a_random_study_takes_the_run_defaults_or_its_flags(sqlite_url: str) -> None:
    sessions = sessions_at(sqlite_url)
    with sessions() as session:
        default = plan_budget(session, BudgetRequest(random=1))
        chosen = plan_budget(session, BudgetRequest(random=1, physics="fast", duration=2.0))
    assert (default.config["physics"], default.config["duration"]) == ("paper", 30.0)
    assert (chosen.config["physics"], chosen.config["duration"]) == ("fast", 2.0)
    # No source run: the rate is timed here, on the study's first robots, one trial each.
    for plan, physics in ((default, "paper, 30 s"), (chosen, "fast, 2 s")):
        assert plan.timed_here == 1 and plan.seconds_per_evaluation is not None
        assert plan.seconds_per_evaluation > 0
        assert f"under {physics}: at most about" in plan.cost_line()
        assert "1 trial timed here" in plan.cost_line()


def test_a_crashed_budget_job_resumes_to_the_same_result(sqlite_url: str, tmp_path: Path) -> None:
    sessions = sessions_at(sqlite_url)
    run_id = finished_run(sessions)
    request = BudgetRequest(random=1, from_run=run_id, evolved=1, seed=2, **TINY_STUDY)
    with sessions() as session:
        plan = plan_budget(session, request)
    reference, job_id = create_budget(sessions, plan), create_budget(sessions, plan)
    JobCoordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(reference)
    with pytest.raises(Crash):
        JobCoordinator(sessions=sessions, dispatcher=CrashingDispatcher(after=1)).run(job_id)
    with sessions() as session:
        assert db.job_progress(session, [job_id])[job_id].done == 1
    JobCoordinator(sessions=sessions, dispatcher=LocalDispatcher()).run(job_id)
    finished = dump_job(sessions, job_id)
    assert finished == dump_job(sessions, reference) and finished["status"] == "finished"
    for idx, samples in finished["samples"].items():
        fitnesses = [fitness for _, _, fitness, _ in samples]
        assert 1 <= len(fitnesses) <= 4
        stalled = len(fitnesses) - 1 - int(np.argmax(fitnesses))
        assert len(fitnesses) == 4 or stalled == 2, (idx, fitnesses)
    # The evolved-own-first task's first sample is the robot's learned controller.
    with sessions() as session:
        first = db.job_samples(session, job_id, 1)[0]
        job = db.get_job(session, job_id)
        assert job is not None
        requests = task_requests(job, db.job_tasks(session, job_id))
    assert first.params == plan.tasks[1].x0
    assert {(r.patience, r.learning_budget) for r in requests} == {(2, 4)}

    report = write_report(url=sqlite_url, out=tmp_path / "report", robots=False)
    names = {path.name for path in report.files}
    assert {"budget.pdf", "budget.png", "budget.svg"} <= names
    summary = (tmp_path / "report" / "summary.md").read_text()
    assert f"Budget study job {job_id}:" in summary  # the latest finished one
    assert "samples to 50 %" in summary and "| evolved-random-first | 1 |" in summary


def test_above_the_threshold_needs_yes_and_writes_nothing(sqlite_url: str) -> None:
    sessions = sessions_at(sqlite_url)
    flags = ["--random", "1001", "--max-samples", "100", "--queue-only", "--db", sqlite_url]
    out = run_cli("budget-study", *flags)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert "at most 100,100 evaluations" in lines[0] and "1001 random" in lines[0]
    assert lines[-1].startswith("robofarm: error: --yes:") and len(lines) == 2
    assert _jobs(sessions) == 0
    small = ["--random", "2", "--max-samples", "3", "--patience", "1"]
    out = run_cli("budget-study", *small, "--preset", "fast", "--queue-only", "--db", sqlite_url)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout) == 1 and _jobs(sessions) == 1
    listed = run_cli("job", "list", "--db", sqlite_url)
    assert "budget" in listed.stdout and "0/2" in listed.stdout


@pytest.mark.parametrize(
    ("flags", "named"),
    [
        (["--patience", "0"], "--patience"),
        (["--max-samples", "many"], "--max-samples"),
        (["--evolved", "3"], "--evolved: give --from-run R and --evolved N together"),
        (["--from-run", "1", "--evolved", "9"], "--evolved: run 1's last population holds 4"),
        (["--from-run", "1", "--evolved", "1", "--preset", "fast"], "--preset: a study of a run"),
        (["--from-run", "7", "--evolved", "1"], "--from-run: no run 7"),
        (["--random", "0"], "--random: the study needs random robots, evolved ones, or both"),
    ],
)
def test_bad_flags_are_one_line_naming_them(sqlite_url: str, flags: list[str], named: str) -> None:
    finished_run(sessions_at(sqlite_url))
    out = run_cli("budget-study", *flags, "--queue-only", "--db", sqlite_url)
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1 and named in out.stderr


def test_a_random_study_is_driven_and_reported_without_runs(
    sqlite_url: str, tmp_path: Path
) -> None:
    tiny = ["--max-samples", "3", "--patience", "1", "--preset", "fast", "--duration", "1"]
    made = run_cli("budget-study", "--random", "2", *tiny, "--local", "--db", sqlite_url)
    assert made.returncode == 0, made.stderr
    assert "job 1 (budget): finished, 2/2 robots done" in made.stdout
    listed = run_cli("job", "list", "--db", sqlite_url)
    assert "random robots" in listed.stdout and "2/2" in listed.stdout
    out = tmp_path / "study"
    report = run_cli("budget-report", "--out", str(out), "--db", sqlite_url)
    assert report.returncode == 0, report.stderr
    assert "budget study job 1" in report.stdout
    assert {p.name for p in out.iterdir()} == {
        "budget.md",
        "budget.pdf",
        "budget.png",
        "budget.svg",
    }
    assert "| random | 2 |" in (out / "budget.md").read_text()
    # Not empty now: refused without --force; a job that is not there is named.
    again = run_cli("budget-report", "--out", str(out), "--db", sqlite_url)
    assert again.returncode == 2 and "--out" in again.stderr
    missing = run_cli("budget-report", "9", "--out", str(tmp_path / "x"), "--db", sqlite_url)
    assert missing.returncode == 2 and "job: no job 9" in missing.stderr


def test_a_refused_random_study_makes_no_database(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'fresh.sqlite'}"
    out = run_cli("budget-study", "--random", "1001", "--max-samples", "100", "--db", url)
    assert out.returncode == 2 and "--yes:" in out.stderr
    assert list(tmp_path.iterdir()) == []
