"""``robofarm posthoc``: more learning for a generation's population (the paper's Table 1), and
``robofarm job``: list, show, resume and cancel jobs.

Making the job writes rows only (``experiments.posthoc``), and what it will cost is printed
first: a job above ``posthoc.YES_ABOVE_CPU_HOURS`` is refused without ``--yes`` (exit 2),
before anything is written. Ray and the learner are loaded only to drive.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping
from typing import TYPE_CHECKING

from robofarm.cli.common import (
    Subparsers,
    add_commands,
    add_db,
    add_farm,
    positive_int,
    seed_number,
)

if TYPE_CHECKING:
    from robofarm.db import JobRow, SessionFactory

__all__ = ["add_parsers"]


class _Error(ValueError):
    """Bad input: exit 2 through ``cli.main``."""


def _sessions(url: str | None, *, create: bool) -> SessionFactory:
    from robofarm.cli.common import sessions_for as sessions

    return sessions(url, create=create)


def _generation(text: str) -> int | None:
    """``last`` (None) or a whole number >= 0."""
    if text == "last":
        return None
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(
            f"must be 'last' or a whole number >= 0, got {text[:40]!r}"
        )
    return value


def _show(summary: dict[str, object], *, json_output: bool) -> None:
    if json_output:
        print(json.dumps(summary, indent=2))
        return

    def fitness(key: str) -> str:
        value = summary[key]
        return "-" if not isinstance(value, float) else f"{value:.4f}"

    print(
        f"job {summary['job']} ({summary['kind']}): {summary['status']}, "
        f"{summary['tasks_done']}/{summary['tasks']} robots done "
        f"({summary['tasks_failed']} failed), {summary['evaluations']:,}/"
        f"{summary['max_evaluations']:,} evaluations; mean fitness before "
        f"{fitness('mean_fitness_before')}, after {fitness('mean_fitness_after')}"
    )


def _drive(sessions: SessionFactory, job_id: int, args: argparse.Namespace) -> int:
    from robofarm.coordinator.job_driving import drive_job
    from robofarm.coordinator.stopping import Stopped
    from robofarm.db.naming import db_option

    try:
        summary = drive_job(
            sessions,
            job_id,
            local=args.local,
            ray_address=args.ray_address,
            progress=not args.json or not sys.stderr.isatty(),
            lease_ttl=args.lease_ttl,
        )
    except Stopped:
        sys.stderr.write(
            f"robofarm: job {job_id} is resumable: "
            f"`robofarm job resume {job_id}{db_option(args.db)}`\n"
        )
        raise
    _show(summary, json_output=args.json)
    return 0


_FLAGS = {
    "runs": "RUN",
    "study": "--study",
    "generation": "--generation",
    "samples": "--samples",
    "seed": "--seed",
    "name": "--name",
}


def as_flag(message: str, flags: Mapping[str, str]) -> str:
    """``samples: ...`` as the command line spells it (``flags``): ``--samples: ...``."""
    field, sep, rest = message.partition(":")
    return f"{flags[field]}:{rest}" if sep and field in flags else message


def cmd_posthoc(args: argparse.Namespace) -> int:
    from robofarm.experiments.posthoc import PosthocRequest, create_posthoc, plan_posthoc

    if (args.run is None) == (args.study is None):
        raise _Error("posthoc: give a RUN or --study S, one of them")
    sessions = _sessions(args.db, create=False)
    try:
        request = PosthocRequest(
            runs=() if args.run is None else (args.run,),
            study=args.study,
            generation=args.generation,
            samples=args.samples,
            seed=args.seed,
            name=args.name,
        )
        with sessions() as session:
            plan = plan_posthoc(session, request)
    except ValueError as error:
        raise _Error(as_flag(str(error), _FLAGS)) from None
    confirm_cost("posthoc", plan.cost_line(), plan.evaluations, plan.cpu_hours, yes=args.yes)
    job_id = create_posthoc(sessions, plan)
    return queue_or_drive(sessions, job_id, len(plan.tasks), args)


def confirm_cost(
    command: str,
    line: str,
    evaluations: int,
    hours: float | None,
    *,
    yes: bool,
    what: str = "job",
) -> None:
    """Print what the job (or ``what``: a study) will cost and refuse one above the
    threshold without ``--yes`` (exit 2), before anything is written: every command that
    makes work's check (``budget``, ``study create``)."""
    from robofarm.experiments.posthoc import YES_ABOVE_CPU_HOURS, needs_yes

    sys.stderr.write(f"robofarm {command}: {line}\n")
    if needs_yes(evaluations, hours) and not yes:
        cost = f"{evaluations:,} evaluations" if hours is None else f"{hours:,.1f} CPU-hours"
        raise _Error(
            f"--yes: this {what} costs {cost}, above the {YES_ABOVE_CPU_HOURS:g} CPU-hour "
            "threshold; add --yes to make it"
        )


def queue_or_drive(
    sessions: SessionFactory, job_id: int, tasks: int, args: argparse.Namespace
) -> int:
    """After the job is written: print its id (``--queue-only``) or drive it here."""
    from robofarm.db.naming import db_option

    if args.queue_only:
        sys.stderr.write(
            f"job {job_id}: {tasks} tasks queued; drive it with "
            f"`robofarm job resume {job_id}{db_option(args.db)}`\n"
        )
        print(job_id)
        return 0
    sys.stderr.write(f"job {job_id}: {tasks} tasks\n")
    return _drive(sessions, job_id, args)


def cmd_job_list(args: argparse.Namespace) -> int:
    from robofarm.coordinator.job_driving import jobs_table

    print(jobs_table(_sessions(args.db, create=False)))
    return 0


def cmd_job_status(args: argparse.Namespace) -> int:
    from robofarm.coordinator.job_driving import job_summary

    _show(job_summary(_sessions(args.db, create=False), args.job), json_output=args.json)
    return 0


def cmd_job_resume(args: argparse.Namespace) -> int:
    from robofarm import db

    sessions = _sessions(args.db, create=False)
    with sessions() as session:
        job = db.get_job(session, args.job)
    if job is None:
        raise _Error(f"job: no job {args.job}")
    if job.status in db.TERMINAL_RUN_STATUSES:
        raise _Error(f"job {job.id}: is {job.status}, nothing to resume")
    _take_over_dead(sessions, job)
    return _drive(sessions, job.id, args)


def _take_over_dead(sessions: SessionFactory, job: JobRow) -> None:
    """Expire a live lease whose holder ran on this host and is gone (a SIGKILL), as
    ``robofarm resume`` does for runs; a live holder keeps it (the claim then says so)."""
    from datetime import UTC, datetime

    from robofarm import db
    from robofarm.coordinator.takeover import Holder

    owner = job.lease_owner
    if owner is None or job.lease_expires_at is None or job.lease_expires_at <= datetime.now(UTC):
        return
    holder = Holder.parse(owner)
    if holder is None or not holder.is_dead_here():
        return
    with sessions() as session:
        db.expire_job_lease(session, job.id, owner)
        session.commit()
    sys.stderr.write(
        f"job {job.id}: its coordinator (pid {holder.pid} on this host) is gone: taking over\n"
    )


def cmd_job_cancel(args: argparse.Namespace) -> int:
    from robofarm import db

    sessions = _sessions(args.db, create=False)
    with sessions() as session:
        ended = db.cancel_job(session, args.job)
        session.commit()
    if ended is not None:
        print(f"job {args.job}: already {ended}")
    else:
        print(f"job {args.job}: cancelled; its coordinator stops and cancels its tasks")
    return 0


def add_parsers(sub: Subparsers) -> None:
    """``posthoc`` and ``job`` with its subcommands."""
    post = sub.add_parser(
        "posthoc",
        help="more learning for every robot of a generation's population (the paper's Table 1)",
    )
    post.add_argument("run", nargs="?", type=positive_int, help="run id (or --study)")
    post.add_argument("--study", type=positive_int, help="every run of this study")
    post.add_argument(
        "--generation",
        type=_generation,
        default=None,
        help="whose population: 'last' (default: each run's last) or a number",
    )
    post.add_argument(
        "--samples",
        type=positive_int,
        default=500,
        help="BO samples per robot, x0 included (default %(default)s)",
    )
    post.add_argument("--seed", type=seed_number, default=0, help="the job's seed (default 0)")
    post.add_argument("--name", help="a label for the job")
    post.add_argument("--yes", action="store_true", help="make a job above the cost threshold")
    post.add_argument("--queue-only", action="store_true", help="only create the job (queued)")
    add_db(post)
    add_farm(post)
    post.set_defaults(func=cmd_posthoc)

    job = sub.add_parser(
        "job",
        help="jobs (post-hoc learning): list, status, resume, cancel",
        description="Jobs (post-hoc learning): list, status, resume, cancel.",
    )
    jsub = add_commands(job)
    listing = jsub.add_parser("list", help="every job with its progress")
    add_db(listing)
    listing.set_defaults(func=cmd_job_list)
    status = jsub.add_parser("status", help="one job's progress and fitness before and after")
    status.add_argument("job", type=positive_int, help="job id")
    status.add_argument("--json", action="store_true", help="print JSON")
    add_db(status)
    status.set_defaults(func=cmd_job_status)
    resume = jsub.add_parser("resume", help="drive a job to its end in this process")
    resume.add_argument("job", type=positive_int, help="job id")
    add_db(resume)
    add_farm(resume)
    resume.set_defaults(func=cmd_job_resume)
    cancel = jsub.add_parser("cancel", help="cancel a job (its coordinator stops its tasks)")
    cancel.add_argument("job", type=positive_int, help="job id")
    add_db(cancel)
    cancel.set_defaults(func=cmd_job_cancel)
