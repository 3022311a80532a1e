"""``robofarm slurm``: a study (or the queued work) as a Slurm batch job that requeues itself
until the work is done; ``robofarm slurm-drive``: that job's coordinator.

``slurm`` only reads the database: it sizes what is left, writes the script
(``coordinator.slurm``) and, with ``--submit``, hands it to ``sbatch`` after the cost check
every command that makes work keeps (``--yes`` above the threshold).
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from robofarm.cli.common import (
    Subparsers,
    UsageError,
    add_db,
    concurrent_runs,
    positive_float,
    positive_int,
)

if TYPE_CHECKING:
    from robofarm.coordinator.allocation import Backlog

__all__ = ["add_parsers"]

SQLITE_REFUSAL = (
    "a Slurm job's coordinator may run on any node of the cluster, and each requeue on "
    "another; a SQLite file would have to live on the shared file system (NFS, Lustre, "
    "GPFS), whose locking SQLite cannot rely on. Give a PostgreSQL URL that every compute "
    "node reaches (docs/hpc.md)"
)


def _database(url: str | None) -> str:
    """The URL the job will use, refused (exit 2) if it is a SQLite file."""
    from robofarm.db.engine import parse_url, resolve_url

    parsed = parse_url(url)
    if parsed.get_backend_name() == "sqlite":
        raise UsageError(f"--db: {parsed.render_as_string(hide_password=True)}: {SQLITE_REFUSAL}")
    resolved = resolve_url(url)
    return resolved if isinstance(resolved, str) else resolved.render_as_string(False)


def _fingerprints(left: Backlog) -> tuple[str, ...]:
    found = {run.fingerprint for run in left.runs} | {job.fingerprint for job in left.jobs}
    return tuple(sorted(f for f in found if f is not None))


def _jobs_left(left: Backlog) -> tuple[int, float | None]:
    """The jobs' evaluations still to come and their CPU seconds (None: a rate unknown)."""
    from robofarm.worker.presets import estimated_trial_seconds

    evaluations = 0
    seconds: float | None = 0.0
    for job in left.jobs:
        p = left.progress[job.id]
        count = max(0, p.max_evaluations - p.evaluations)
        evaluations += count
        physics, duration = job.config.get("physics"), job.config.get("duration")
        if seconds is not None and isinstance(physics, str) and duration is not None:
            seconds += count * estimated_trial_seconds(physics, float(duration))
        else:
            seconds = None
    return evaluations, seconds


def cmd_slurm(args: argparse.Namespace) -> int:
    from robofarm.cli.common import sessions_for
    from robofarm.cli.posthoc import confirm_cost
    from robofarm.coordinator.allocation import backlog
    from robofarm.coordinator.slurm import (
        BatchJob,
        SlurmError,
        expected_jobs,
        format_time_limit,
        parse_time_limit,
        sbatch_command,
        submit,
    )
    from robofarm.db.naming import db_option, shown
    from robofarm.experiments.cost import runs_left_cost
    from robofarm.experiments.posthoc import cpu_hours

    if args.study is None and not args.queued:
        raise UsageError("slurm: give --study N or --queued, one of them")
    url = _database(args.db)
    time_limit = parse_time_limit(args.time)
    sessions = sessions_for(args.db, create=False)
    if args.study is not None:
        from robofarm import db

        with sessions() as session:
            if db.get_study(session, args.study) is None:
                raise UsageError(f"--study {args.study}: no such study in {shown(args.db)}")
    left = backlog(sessions, args.study)
    what = f"study {args.study}" if args.study is not None else "the queued work"
    if left.empty:
        print(f"{what}: every run has ended; nothing to submit")
        return 0
    script = Path(args.out or f"robofarm-{_name(args.study)}.sbatch").absolute()
    try:
        job = BatchJob(
            study=args.study,
            database_url=url,
            nodes=args.nodes,
            cpus_per_node=args.cpus_per_node,
            tasks_per_node=args.tasks_per_node,
            time_limit=time_limit,
            warning=args.warning,
            script=script,
            python=Path(args.python or sys.executable).absolute(),
            physics=_fingerprints(left),
            partition=args.partition,
            account=args.account,
            memory=args.mem,
            object_store_mb=args.object_store_mb,
            extra=tuple(args.sbatch_option or ()),
            concurrent_runs=args.concurrent_runs,
        )
    except SlurmError as error:
        raise UsageError(str(error)) from None
    runs = runs_left_cost(left.runs)
    job_evaluations, job_seconds = _jobs_left(left)
    evaluations = runs.evaluations + job_evaluations
    seconds = None if job_seconds is None else runs.cpu_seconds + job_seconds
    hours = cpu_hours(evaluations, None if seconds is None else seconds / max(1, evaluations))
    parts = [f"{runs.runs:,} runs"] + ([f"{len(left.jobs):,} jobs"] if left.jobs else [])
    digits = 0 if hours is not None and hours >= 10 else 2
    cost = f"about {hours:,.{digits}f} CPU-hours" if hours is not None else "CPU-hours unknown"
    line = f"{what}: {' and '.join(parts)} left, {evaluations:,} evaluations, {cost}"
    if seconds is not None:
        jobs = expected_jobs(seconds, cpus=job.cpus, time_limit=time_limit, warning=job.warning)
        line += (
            f"; on {job.nodes} node{'s' if job.nodes != 1 else ''} x {job.cpus_per_node} CPUs for "
            f"{format_time_limit(time_limit)} a job: at least {jobs} job"
            + ("s" if jobs != 1 else "")
            + " (every CPU busy; `robofarm bench farm` measures how busy)"
        )
    _warn_other_physics(job.physics)
    if args.submit:
        confirm_cost("slurm", line, evaluations, hours, yes=args.yes, what=what)
        try:
            sbatch_command()
        except SlurmError as error:
            raise UsageError(str(error)) from None
    else:
        sys.stderr.write(f"robofarm slurm: {line}\n")
    _write(script, job.text(written_by=_command_line()), force=args.force)
    if not args.submit:
        sys.stderr.write(f"robofarm slurm: wrote {script}; submit it with `sbatch {script}`\n")
        print(script)
        return 0
    try:
        job_id = submit(script)
    except SlurmError as error:
        raise UsageError(str(error)) from None
    log = str(job.log).replace("%j", job_id)
    status = (
        f"robofarm study status {args.study}{db_option(args.db)}"
        if args.study is not None
        else f"robofarm runs{db_option(args.db)}"
    )
    sys.stderr.write(
        f"robofarm slurm: submitted batch job {job_id} ({script}); its log: {log}; "
        f"`squeue -j {job_id}`, `{status}`\n"
    )
    print(job_id)
    return 0


def _name(study: int | None) -> str:
    return f"study-{study}" if study is not None else "queued"


def _command_line() -> str:
    return shlex.join(["robofarm", *sys.argv[1:]])


def _warn_other_physics(wanted: tuple[str, ...]) -> None:
    """Say so when this machine is not of the work's physics: the job's nodes must be."""
    from robofarm.worker.stack import current_without_mujoco

    here = current_without_mujoco().fingerprint
    if wanted and here not in wanted:
        sys.stderr.write(
            f"robofarm slurm: note: this machine simulates physics {here}, the work needs "
            f"{' or '.join(wanted)}; the job's nodes of other physics will not join\n"
        )


def _write(path: Path, text: str, *, force: bool) -> None:
    """Write the script (mode 0700: it holds the database URL), never over a file unasked."""
    if path.exists() and not force:
        raise UsageError(f"--out: {path} exists; give another --out, or --force to replace it")
    if path.parent and not path.parent.is_dir():
        raise UsageError(f"--out: {path.parent}: no such directory")
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o700)
    with os.fdopen(fd, "w", encoding="utf-8") as handle:
        handle.write(text)
    path.chmod(0o700)


def cmd_slurm_drive(args: argparse.Namespace) -> int:
    from robofarm.cli.common import sessions_for

    if args.study is None and not args.queued:
        raise UsageError("slurm-drive: give --study N or --queued, one of them")
    from robofarm.coordinator.allocation import drive_allocation

    def log(message: str) -> None:
        sys.stderr.write(f"robofarm slurm-drive: {message}\n")
        sys.stderr.flush()

    return drive_allocation(
        sessions_for(args.db, create=False),
        study=args.study,
        ray_address=args.ray_address,
        nodes=args.nodes,
        log=log,
        progress="lines",
        concurrent_runs=args.concurrent_runs,
        lease_ttl=args.lease_ttl,
        poll_seconds=args.poll,
        join_timeout=args.join_timeout,
    )


def _add_work(parser: argparse.ArgumentParser) -> None:
    work = parser.add_mutually_exclusive_group()
    work.add_argument("--study", type=positive_int, help="the study whose runs the job drives")
    work.add_argument(
        "--queued", action="store_true", help="every queued or stopped run and job instead"
    )


def add_parsers(sub: Subparsers) -> None:
    """``slurm`` and ``slurm-drive``."""
    slurm = sub.add_parser(
        "slurm",
        help="write (and --submit) a Slurm batch job that drives a study across requeues",
        description="Write the batch script that drives a study (or every queued run and "
        "job) on a Slurm cluster: Ray's head and workers as srun steps, the coordinator "
        "beside them; at the time limit it stops cleanly and requeues itself until the work "
        "is done. Prints what is left (CPU-hours, the jobs to expect) first. docs/hpc.md.",
    )
    _add_work(slurm)
    slurm.add_argument("--nodes", type=positive_int, default=1, help="Slurm nodes (default 1)")
    slurm.add_argument(
        "--cpus-per-node", type=positive_int, required=True, help="CPUs of each node to use"
    )
    slurm.add_argument(
        "--tasks-per-node",
        type=positive_int,
        default=1,
        help="Ray nodes per Slurm node, splitting its CPUs (default 1)",
    )
    slurm.add_argument(
        "--time",
        required=True,
        help="each job's time limit, as sbatch --time (e.g. 24:00:00 or 2-00)",
    )
    slurm.add_argument(
        "--warning",
        type=positive_int,
        default=180,
        metavar="SECONDS",
        help="Slurm signals the job this long before its limit to stop and requeue "
        "(default %(default)s; at least 30)",
    )
    slurm.add_argument("--partition", help="sbatch --partition")
    slurm.add_argument("--account", help="sbatch --account")
    slurm.add_argument("--mem", help="sbatch --mem, memory per node (e.g. 64G)")
    slurm.add_argument(
        "--object-store-mb",
        type=positive_int,
        default=512,
        help="Ray's object store per Ray node, MB (default %(default)s)",
    )
    slurm.add_argument(
        "--sbatch-option",
        action="append",
        metavar="--NAME[=VALUE]",
        help="another #SBATCH line (repeatable), e.g. --sbatch-option=--qos=long",
    )
    slurm.add_argument(
        "--concurrent-runs",
        type=concurrent_runs,
        default=None,
        metavar="auto|N",
        help="runs driven at once (default auto: sized from the allocation's CPUs)",
    )
    slurm.add_argument(
        "--python", help="the Python with robofarm on every node (default: this one)"
    )
    slurm.add_argument("--out", help="the script to write (default robofarm-study-N.sbatch here)")
    slurm.add_argument("--force", action="store_true", help="replace an existing --out")
    slurm.add_argument("--submit", action="store_true", help="submit it with sbatch")
    slurm.add_argument("--yes", action="store_true", help="submit work above the cost threshold")
    add_db(slurm)
    slurm.set_defaults(func=cmd_slurm)

    drive = sub.add_parser(
        "slurm-drive",
        help="the coordinator of one Slurm job (run by robofarm slurm's batch script)",
        description="Wait for the job's Ray nodes, drive the work until it is done or a "
        "signal stops it (leases released); exit 0 when done, 75 when the job should be "
        "requeued, 1 otherwise.",
    )
    _add_work(drive)
    drive.add_argument("--ray-address", required=True, help="the job's Ray head, HOST:PORT")
    drive.add_argument(
        "--nodes", type=positive_int, default=1, help="Ray nodes the job starts (default 1)"
    )
    drive.add_argument(
        "--concurrent-runs",
        type=concurrent_runs,
        default=None,
        metavar="auto|N",
        help="runs driven at once (default auto)",
    )
    drive.add_argument(
        "--join-timeout",
        type=positive_float,
        default=120.0,
        help="seconds to wait for the nodes to join (default %(default)s)",
    )
    drive.add_argument(
        "--lease-ttl", type=positive_float, default=60.0, help="lease seconds (default 60)"
    )
    drive.add_argument(
        "--poll", type=positive_float, default=5.0, help="seconds between looks (default 5)"
    )
    add_db(drive)
    drive.set_defaults(func=cmd_slurm_drive)
