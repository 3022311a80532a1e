"""``robofarm budget-study``: learning until no further improvement on random and evolved
robots, to choose the learning budget (the paper's budget figure).

The study is a job of kind ``budget`` (``experiments.budget``): its cost is printed and
checked by ``cli.posthoc``'s own code before anything is written, it is driven, resumed and
cancelled as any job (``robofarm job``), and ``robofarm report`` (or ``robofarm budget-
report`` for one study, without runs) draws its figure.
"""

from __future__ import annotations

import argparse

from robofarm.cli.common import (
    Subparsers,
    add_db,
    add_farm,
    positive_int,
    seed_number,
    trial_seconds,
)

__all__ = ["add_parsers"]

DEFAULT_RANDOM = 100
"""Random robots when neither ``--random`` nor ``--from-run`` is given (the paper's)."""

_FLAGS = {
    "random": "--random",
    "from_run": "--from-run",
    "evolved": "--evolved",
    "max_samples": "--max-samples",
    "patience": "--patience",
    "seed": "--seed",
    "name": "--name",
    "physics": "--preset",
    "duration": "--duration",
    "terrain": "--terrain",
}


def cmd_budget_study(args: argparse.Namespace) -> int:
    from robofarm.cli.common import sessions_for as _sessions
    from robofarm.cli.posthoc import _Error, as_flag, confirm_cost, queue_or_drive
    from robofarm.experiments.budget import BudgetRequest, create_budget, plan_budget

    random = args.random
    if random is None:
        random = 0 if args.from_run is not None else DEFAULT_RANDOM
    try:
        request = BudgetRequest(
            random=random,
            from_run=args.from_run,
            evolved=args.evolved,
            max_samples=args.max_samples,
            patience=args.patience,
            seed=args.seed,
            name=args.name,
            physics=args.preset,
            duration=args.duration,
            terrain=args.terrain,
        )
    except ValueError as error:
        raise _Error(as_flag(str(error), _FLAGS)) from None
    try:
        if request.from_run is None:  # random robots only: the database may be made for it
            plan = plan_budget(None, request)
        else:
            with _sessions(args.db, create=False)() as session:
                plan = plan_budget(session, request)
    except ValueError as error:
        raise _Error(as_flag(str(error), _FLAGS)) from None
    confirm_cost("budget-study", plan.cost_line(), plan.evaluations, plan.cpu_hours, yes=args.yes)
    sessions = _sessions(args.db, create=request.from_run is None)
    job_id = create_budget(sessions, plan)
    return queue_or_drive(sessions, job_id, len(plan.tasks), args)


def cmd_budget_report(args: argparse.Namespace) -> int:
    from robofarm.analysis.budget_report import write_budget_report
    from robofarm.cli.common import sessions_for as _sessions

    sessions = _sessions(args.db, create=False)
    written = write_budget_report(
        sessions=sessions, out=args.out, job_id=args.job, force=args.force
    )
    print(
        f"wrote {written.out / 'budget.md'} and budget.pdf, .png and .svg: "
        f"budget study job {written.job_id}"
    )
    return 0


def add_parsers(sub: Subparsers) -> None:
    """``budget-study`` and ``budget-report``."""
    from robofarm.worker.presets import PRESETS

    study = sub.add_parser(
        "budget-study",
        help="learn until no improvement on random and evolved robots (choosing the budget)",
    )
    study.add_argument(
        "--random",
        type=seed_number,
        default=None,
        help=f"random robots (default {DEFAULT_RANDOM}, or 0 with --from-run)",
    )
    study.add_argument("--from-run", type=positive_int, help="take evolved robots from this run")
    study.add_argument(
        "--evolved",
        type=seed_number,
        default=0,
        help="the best this many of the run's last population (each learns twice)",
    )
    study.add_argument(
        "--max-samples",
        type=positive_int,
        default=300,
        help="most samples per robot (default %(default)s)",
    )
    study.add_argument(
        "--patience",
        type=positive_int,
        default=50,
        help="stop after this many without a new best (default %(default)s)",
    )
    study.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        help="physics without --from-run (default: a run's, paper)",
    )
    study.add_argument(
        "--duration", type=trial_seconds, help="trial seconds without --from-run (run default)"
    )
    study.add_argument("--terrain", choices=("rough", "flat"), help="terrain without --from-run")
    study.add_argument("--seed", type=seed_number, default=0, help="the job's seed (default 0)")
    study.add_argument("--name", help="a label for the job")
    study.add_argument("--yes", action="store_true", help="make a job above the cost threshold")
    study.add_argument("--queue-only", action="store_true", help="only create the job (queued)")
    add_db(study)
    add_farm(study)
    study.set_defaults(func=cmd_budget_study)

    report = sub.add_parser(
        "budget-report", help="one budget study's figure and samples to 50 %% and 90 %%"
    )
    report.add_argument(
        "job", nargs="?", type=positive_int, help="job id (default: latest finished)"
    )
    report.add_argument("--out", default="budget-report", help="directory (default %(default)s)")
    report.add_argument("--force", action="store_true", help="write over our own files there")
    add_db(report)
    report.set_defaults(func=cmd_budget_report)
