"""``robofarm run``, ``resume``, ``coordinator``, ``cancel`` and ``runs``: making, driving,
continuing, stopping and listing runs from a terminal."""

from __future__ import annotations

import argparse
import math
import sys
import time
from datetime import UTC, datetime
from typing import TYPE_CHECKING

from robofarm.cli.common import (
    Subparsers,
    UsageError,
    add_db,
    add_farm,
    add_polling,
    engine_for,
    existing_run,
    farm_options,
    print_json,
    seed_number,
    sessions_for,
)
from robofarm.cli.listing import STATES

if TYPE_CHECKING:
    from robofarm.db import RunRow, SessionFactory


def cmd_run(args: argparse.Namespace) -> int:
    from robofarm.coordinator.launch import create_run, make_config

    config = make_config(preset=args.preset, config_file=args.config, sets=args.set, seed=args.seed)
    from robofarm.db.naming import db_option  # only now: a rejected config needs no database

    sessions = sessions_for(args.db, create=True)
    run_id = create_run(sessions, config=config, name=args.name)
    on_db = db_option(args.db)
    if args.queue_only:
        # A queued run is driven by whichever coordinator claims it, not by `resume`.
        sys.stderr.write(
            f"run {run_id} queued; a coordinator drives it: `robofarm coordinator{on_db}` "
            f"(or `robofarm serve{on_db}`)\n"
        )
        if args.json:
            print_json({"run": run_id, "status": "queued"})
        else:
            print(run_id)  # alone on its line: scripts read it with $(robofarm run --queue-only)
        return 0
    sys.stderr.write(
        f"run {run_id} created; resume it with "
        f"`robofarm resume {run_id}{on_db}{farm_options(args)}`\n"
    )
    return _drive_and_report(sessions, run_id, args, command="run")


def cmd_resume(args: argparse.Namespace) -> int:
    """Continue a run; what the database alone can answer (no such run, nothing left to
    do, another coordinator's live lease) is answered before Ray or the learner is loaded,
    since starting a farm to find that out takes seconds."""
    from robofarm import db

    sessions = sessions_for(args.db, create=False)
    run = existing_run(sessions, args.run, args.db)
    if run.status == "finished":
        sys.stderr.write(f"run {run.id}: already finished, nothing to resume\n")
        _print_summary(_finished_summary(sessions, run), json_output=args.json)
        return 0
    if run.status in db.TERMINAL_RUN_STATUSES:
        raise UsageError(f"run {run.id}: is {run.status}, nothing to resume")
    _refuse_other_physics(run)
    _await_lease(sessions, run, args)
    return _drive_and_report(sessions, run.id, args, command="resume")


def _refuse_other_physics(run: RunRow) -> None:
    """A run is continued only under the physics it was recorded with. There is no
    override: a run whose generations were simulated by two physics is a result of
    neither, and same seed, same database would no longer hold. A run recorded before
    stacks were stored (unknown) is resumed as before."""
    from robofarm.worker.stack import Stack, current, differences_of

    if run.stack is None or run.fingerprint is None:
        return
    here = current(native_filter=False)
    if here.fingerprint == run.fingerprint:
        return
    recorded = Stack.from_dict(run.stack)
    changed = "; ".join(differences_of(recorded, here))
    revision = f" at revision {recorded.revision}" if recorded.revision else ""
    raise UsageError(
        f"run {run.id}: recorded under physics {run.fingerprint}, this machine's is "
        f"{here.fingerprint} (run -> here: {changed}); resume it where robofarm is installed "
        f"with the run's versions (pip install -c requirements.lock{revision}), or start a "
        "new run: a run continued under other physics would mix two"
    )


def _await_lease(sessions: SessionFactory, run: RunRow, args: argparse.Namespace) -> None:
    """Return once ``run``'s lease is free to take: at once when it is free, expired, or
    held by a dead process on this host (then expired here); with ``--wait`` after the
    holder lets it expire; else ``LeaseError`` saying how long that will be."""
    from robofarm import db
    from robofarm.coordinator.errors import LeaseError
    from robofarm.coordinator.takeover import Holder, expire_dead_lease
    from robofarm.db.naming import db_option

    while True:
        now = datetime.now(UTC)
        if run.lease_expires_at is None or run.lease_expires_at <= now:
            return
        holder = Holder.parse(run.lease_owner)
        owner = run.lease_owner
        if holder is not None and owner is not None and holder.is_dead_here():
            with sessions() as session:
                expire_dead_lease(session, run.id, owner)
                session.commit()
            sys.stderr.write(
                f"run {run.id}: its coordinator (pid {holder.pid} on this host) is gone: "
                "taking over\n"
            )
            return
        left = (run.lease_expires_at - now).total_seconds()
        if not args.wait:
            raise LeaseError(  # the coordinator's own words, checked again when it claims
                f"run {run.id}: driven by {run.lease_owner} (lease until "
                f"{run.lease_expires_at:%Y-%m-%d %H:%M:%S} UTC, in {math.ceil(left)} s); if "
                f"that coordinator is gone, resume then, or now with `robofarm resume "
                f"{run.id}{db_option(args.db)}{farm_options(args)} --wait`"
            )
        time.sleep(min(max(left, 0.05), 1.0))
        with sessions() as session:
            fresh = db.get_run(session, run.id)
        if fresh is None:
            raise LeaseError(f"run {run.id}: no longer in the database")
        run = fresh


def _finished_summary(sessions: SessionFactory, run: RunRow) -> dict[str, object]:
    """What driving the run printed when it finished, from its last generation's row."""
    from robofarm import db

    with sessions() as session:
        stats = db.generation_stats(session, run.id)
    last = max(stats, key=lambda row: row.generation)
    return {
        "run": run.id,
        "generation": last.generation,
        "evaluations": last.evaluations,
        "best_so_far": last.best_so_far,
        "best": last.best,
        "mean": last.mean,
    }


def _drive_and_report(
    sessions: SessionFactory, run_id: int, args: argparse.Namespace, *, command: str
) -> int:
    """Drive the run here, showing it as ``robofarm coordinator`` does: a bar on a
    terminal, else a line a generation (``--json`` on a terminal: nothing, stdout is JSON)."""
    from robofarm.coordinator.driving import ShownProgress, drive, shown_progress

    shown = shown_progress(quiet=args.json)
    progress: ShownProgress | None = None if args.json and sys.stderr.isatty() else shown

    def log(message: str) -> None:
        sys.stderr.write(f"robofarm {command}: {message}\n")
        sys.stderr.flush()

    summary = drive(
        sessions,
        run_id,
        local=args.local,
        ray_address=args.ray_address,
        progress=progress,
        lease_ttl=args.lease_ttl,
        log=log,
    )
    _print_summary(summary, json_output=args.json)
    return 0


def _print_summary(summary: dict[str, object], *, json_output: bool) -> None:
    if json_output:
        print_json(summary)
    else:
        print(_summary_text(summary))


def _summary_text(summary: dict[str, object]) -> str:
    return (
        f"run {summary['run']} finished: generation {summary['generation']}, "
        f"{summary['evaluations']} evaluations, best so far {summary['best_so_far']:.4f} m"
    )


def cmd_coordinator(args: argparse.Namespace) -> int:
    """Drive runs, showing each: a bar per run on a terminal, else (a log, CI) a line per
    generation, so that a coordinator never stays silent for the minutes a run takes."""
    from tqdm import tqdm

    from robofarm.coordinator.driving import serve_runs, shown_progress

    def log(message: str) -> None:
        tqdm.write(f"robofarm coordinator: {message}", file=sys.stderr)  # above any bars

    finished = serve_runs(
        sessions_for(args.db, create=True),
        local=args.local,
        ray_address=args.ray_address,
        poll_seconds=args.poll,
        once=args.once,
        lease_ttl=args.lease_ttl,
        log=log,
        concurrent_runs=args.concurrent_runs,
        progress=shown_progress(quiet=args.json),
    )
    if args.json:
        print_json({"finished_runs": finished})
    return 0


def cmd_cancel(args: argparse.Namespace) -> int:
    from robofarm import db
    from robofarm.db.naming import shown

    sessions = sessions_for(args.db, create=False)
    with sessions() as session:
        try:
            ended = db.cancel_run(session, args.run)
        except db.NotFoundError:
            raise UsageError(f"run {args.run}: no such run in {shown(args.db)}") from None
        if ended is not None:
            raise UsageError(f"run: run {args.run} is already {ended}")
        session.commit()
    print(f"run {args.run} cancelled; its coordinator stops and cancels its tasks")
    return 0


def cmd_runs(args: argparse.Namespace) -> int:
    engine = engine_for(args.db, create=False)
    from robofarm.cli.listing import runs_json, runs_table
    from robofarm.db.naming import db_option

    try:
        if args.json:
            print_json(runs_json(engine, state=args.status))
        else:
            print(runs_table(engine, db_option=db_option(args.db), state=args.status))
    finally:
        engine.dispose()
    return 0


def add_parsers(sub: Subparsers) -> None:
    """``run``, ``resume``, ``coordinator``, ``cancel`` and ``runs``."""
    from robofarm.coordinator.run_presets import GENERATIONS_MEANING, PRESET_OVERRIDES

    run = sub.add_parser(
        "run",
        help="create a run and drive it to its end",
        description="Create a run and drive it to its end. Its config is a preset with keys "
        "set over it (`robofarm config show PRESET` lists every key with its meaning); "
        f"the key generations counts the {GENERATIONS_MEANING}.",
    )
    run.add_argument(
        "--preset",
        choices=list(PRESET_OVERRIDES),
        default="quick",
        help="the run preset (default %(default)s: a small run in fast physics; paper: the "
        "paper's run; evaluate and render default to the paper physics instead)",
    )
    run.add_argument("--config", help="JSON file of config keys (over the preset)")
    run.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set a config key over the preset, dotted for nesting (mutation.sigma=0.2); "
        "repeatable",
    )
    run.add_argument(
        "--seed", type=seed_number, help="the run's seed, over --set seed= (default 0)"
    )
    run.add_argument("--name", help="a label for the run")
    run.add_argument(
        "--queue-only",
        action="store_true",
        help="only create the run (status queued) and print its id, or with --json "
        '{"run": ID, "status": "queued"}; a coordinator drives it',
    )
    add_db(run)
    add_farm(run)
    run.set_defaults(func=cmd_run)

    resume = sub.add_parser("resume", help="continue a run from the database")
    resume.add_argument("run", type=seed_number, help="run id")
    resume.add_argument(
        "--wait",
        action="store_true",
        help="if another coordinator holds the run, wait until its lease expires",
    )
    add_db(resume)
    add_farm(resume)
    resume.set_defaults(func=cmd_resume)

    daemon = sub.add_parser(
        "coordinator",
        help="drive queued and abandoned runs from the database, several at once on a farm "
        "(--concurrent-runs)",
        description="Drive queued and abandoned runs (and jobs) from the database until "
        "stopped (or, with --once, until none is left), several runs at once on a farm: "
        "--concurrent-runs. Several coordinators may serve one database; a run's lease "
        "decides which drives it.",
    )
    daemon.add_argument("--once", action="store_true", help="return when no run is left to claim")
    add_polling(daemon)
    add_db(daemon)
    add_farm(daemon)
    daemon.set_defaults(func=cmd_coordinator)

    cancel = sub.add_parser("cancel", help="cancel a run (its coordinator stops its tasks)")
    cancel.add_argument("run", type=seed_number, help="run id")
    add_db(cancel)
    cancel.set_defaults(func=cmd_cancel)

    runs = sub.add_parser(
        "runs",
        help="list the runs in the database: state, progress, best fitness, physics, times",
    )
    add_db(runs)
    runs.add_argument(
        "--json",
        action="store_true",
        help="print a JSON list of the runs, each with its stack, fingerprint and waiting note",
    )
    runs.add_argument(
        "--status",
        choices=STATES,
        help="only runs in this state (running: a coordinator drives it now; stopped: "
        "nothing does, resumable; default: every run)",
    )
    runs.set_defaults(func=cmd_runs)
