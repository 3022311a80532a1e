"""``robofarm study``: create a study (a TOML design or a preset), show its progress, cancel
or resume all its runs.

``create`` writes rows only (``experiments.studies``): no Ray and no MuJoCo are loaded, so the
paper's 48 runs are queued in well under a second; a coordinator drives them.
"""

from __future__ import annotations

import argparse
import json
import sys
from datetime import UTC, datetime
from typing import TYPE_CHECKING

from robofarm.cli.common import (
    Subparsers,
    add_commands,
    add_concurrent_runs,
    add_db,
    add_farm,
    positive_int,
)

if TYPE_CHECKING:
    from robofarm.db import SessionFactory, StudyRow
    from robofarm.experiments.studies import StudyProgress

__all__ = ["add_parsers"]


class _Error(ValueError):
    """Bad input (a study that is not there): exit 2 through ``cli.main``."""


def _sessions(url: str | None, *, create: bool) -> SessionFactory:
    from robofarm.cli.common import sessions_for as sessions

    return sessions(url, create=create)


def _study(sessions: SessionFactory, study_id: int, url: str | None) -> StudyRow:
    from robofarm import db
    from robofarm.db.naming import shown

    with sessions() as session:
        study = db.get_study(session, study_id)
    if study is None:
        raise _Error(f"study {study_id}: no such study in {shown(url)}")
    return study


def cmd_create(args: argparse.Namespace) -> int:
    from robofarm.experiments.design import read_design, study_preset

    if (args.file is None) == (args.preset is None):
        raise _Error("study create: give a FILE.toml or --preset, one of them")
    design = study_preset(args.preset) if args.file is None else read_design(args.file)
    from robofarm.cli.posthoc import confirm_cost
    from robofarm.db.naming import db_option
    from robofarm.experiments.cost import runs_cost

    cost = runs_cost([run.config for run in design.runs()])
    confirm_cost(
        "study create",
        cost.cost_line(),
        cost.evaluations,
        cost.cpu_hours,
        yes=args.yes,
        what="study",
    )
    from robofarm.experiments.studies import create_study

    study_id, run_ids = create_study(_sessions(args.db, create=True), design)
    conditions = len(design.conditions)
    on_db = db_option(args.db)
    sys.stderr.write(
        f"study {study_id} ({design.name}): {len(run_ids)} runs queued, {conditions} "
        f"conditions x {len(design.seeds)} seeds (runs {run_ids[0]}-{run_ids[-1]}); "
        f"a coordinator drives them: `robofarm coordinator{on_db}` "
        f"(or `robofarm study resume {study_id}{on_db}`)\n"
    )
    print(study_id)
    return 0


def _eta(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    minutes, _ = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d} h" if hours < 48 else f"{hours / 24:.1f} days"


def _progress_text(progress: StudyProgress) -> str:
    lines = [
        f"study {progress.id} ({progress.name}): {progress.status}, "
        f"{progress.fraction_done:.1%} of its evaluations done, "
        f"time left {_eta(progress.eta_seconds)}",
        f"{'condition':<48}  {'runs':>4}  {'finished':>8}  {'evaluations':>21}  best so far",
    ]
    for condition in progress.conditions:
        bests = [run.best_so_far for run in condition.runs if run.best_so_far is not None]
        best = f"{sum(bests) / len(bests):.3f} (mean)" if bests else "-"
        done = f"{condition.evaluations:,}/{condition.max_evaluations:,}"
        lines.append(
            f"{condition.label:<48}  {len(condition.runs):>4}  {condition.finished:>8}  "
            f"{done:>21}  {best}"
        )
    return "\n".join(lines)


def _progress_json(progress: StudyProgress) -> dict[str, object]:
    from dataclasses import asdict

    data = asdict(progress)
    data["created_at"] = progress.created_at.isoformat()
    return data


def cmd_status(args: argparse.Namespace) -> int:
    from robofarm import db
    from robofarm.db.naming import db_option
    from robofarm.experiments.studies import study_progress

    sessions = _sessions(args.db, create=False)
    if args.study is not None:
        study = _study(sessions, args.study, args.db)
        with sessions() as session:
            progress = study_progress(session, study, now=datetime.now(UTC))
        if args.json:
            print(json.dumps(_progress_json(progress), indent=2))
        else:
            print(_progress_text(progress))
        return 0
    with sessions() as session:
        studies = db.list_studies(session)
        shown = [study_progress(session, study) for study in studies]
    if args.json:
        print(json.dumps([_progress_json(progress) for progress in shown], indent=2))
        return 0
    if not shown:
        print(f"no studies yet: `robofarm study create --preset paper-study{db_option(args.db)}`")
        return 0
    print(f"{'id':>4}  {'status':<9}  {'runs':>4}  {'done':>6}  {'time left':>10}  name")
    for progress in shown:
        runs = sum(len(condition.runs) for condition in progress.conditions)
        print(
            f"{progress.id:>4}  {progress.status:<9}  {runs:>4}  {progress.fraction_done:>6.1%}  "
            f"{_eta(progress.eta_seconds):>10}  {progress.name}"
        )
    return 0


def cmd_cancel(args: argparse.Namespace) -> int:
    from robofarm import db

    sessions = _sessions(args.db, create=False)
    _study(sessions, args.study, args.db)
    with sessions() as session:
        cancelled = db.cancel_study(session, args.study)
        session.commit()
    if not cancelled:
        print(f"study {args.study}: every run had already ended; nothing to cancel")
    else:
        print(
            f"study {args.study}: {len(cancelled)} runs cancelled; their coordinators stop "
            "and cancel their tasks"
        )
    return 0


def cmd_resume(args: argparse.Namespace) -> int:
    """Drive the study's unfinished runs in this process, several at once on Ray (as
    ``robofarm coordinator --concurrent-runs`` does, sized from the farm by default); a
    run another coordinator holds a live lease on is left to it."""
    from robofarm import db
    from robofarm.db.naming import db_option

    sessions = _sessions(args.db, create=False)
    _study(sessions, args.study, args.db)
    with sessions() as session:
        runs = [
            run
            for run in db.list_runs(session, study_id=args.study)
            if run.status not in db.TERMINAL_RUN_STATUSES
        ]
    if not runs:
        print(f"study {args.study}: every run has ended; nothing to resume")
        return 0
    now = datetime.now(UTC)
    free = []
    for run in runs:
        if run.lease_expires_at is not None and run.lease_expires_at > now:
            sys.stderr.write(f"run {run.id}: driven by {run.lease_owner}; left to it\n")
        else:
            free.append(run.id)
    if not free:
        sys.stderr.write(
            f"study {args.study}: its runs are all driven by other coordinators; "
            f"see `robofarm study status {args.study}{db_option(args.db)}`\n"
        )
        print(f"study {args.study}: drove 0 runs to their end")
        return 0
    from tqdm import tqdm

    from robofarm.coordinator.driving import (  # only now: it loads the farm and the learner
        serve_runs,
        shown_progress,
    )

    def log(message: str) -> None:
        tqdm.write(f"robofarm study resume: {message}", file=sys.stderr)  # above any bars

    driven = serve_runs(
        sessions,
        local=args.local,
        ray_address=args.ray_address,
        poll_seconds=1.0,
        once=True,
        lease_ttl=args.lease_ttl,
        log=log,
        concurrent_runs=args.concurrent_runs,
        progress=shown_progress(quiet=args.json),
        run_ids=set(free),
    )
    print(f"study {args.study}: drove {driven} runs to their end")
    return 0


def add_parsers(sub: Subparsers) -> None:
    """``study`` with its subcommands."""
    study = sub.add_parser(
        "study",
        help="a study: factors x levels x seeds as runs, created, watched, resumed",
        description="A study: factors x levels x seeds as runs, created, watched, resumed.",
    )
    ssub = add_commands(study)
    create = ssub.add_parser("create", help="queue every run of a design (no Ray is started)")
    create.add_argument(
        "file", nargs="?", help="the design, a TOML file (see docs/guide.md, Studies)"
    )
    create.add_argument("--preset", help="a shipped design instead: paper-study or paper-reduced")
    create.add_argument(
        "--yes",
        action="store_true",
        help="make a study above the cost threshold (1 CPU-hour, as posthoc; the cost is "
        "printed first)",
    )
    add_db(create)
    create.set_defaults(func=cmd_create)

    status = ssub.add_parser("status", help="every study, or one's conditions and progress")
    status.add_argument("study", nargs="?", type=positive_int, help="study id (default: list them)")
    status.add_argument("--json", action="store_true", help="print JSON")
    add_db(status)
    status.set_defaults(func=cmd_status)

    cancel = ssub.add_parser("cancel", help="cancel every run of a study that has not ended")
    cancel.add_argument("study", type=positive_int, help="study id")
    add_db(cancel)
    cancel.set_defaults(func=cmd_cancel)

    resume = ssub.add_parser("resume", help="drive a study's unfinished runs in this process")
    resume.add_argument("study", type=positive_int, help="study id")
    add_db(resume)
    add_farm(resume)
    add_concurrent_runs(resume)
    resume.set_defaults(func=cmd_resume)
