"""``robofarm``: the one command in front of every component.

Bad input of any kind (a flag, a file, a genome) ends with exit code 2 and a single line
naming what to fix; a traceback here would mean a bug in robofarm, not in the user's input.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import signal
import sys
import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

import numpy as np
from sqlalchemy.exc import DatabaseError, OperationalError

from robofarm import robot
from robofarm.coordinator.errors import FarmError, LeaseError, RunCancelled
from robofarm.coordinator.stopping import Stopped, received
from robofarm.db.errors import TransientError

if TYPE_CHECKING:
    from robofarm.db import RunRow, SessionFactory
from robofarm.worker.presets import PRESETS, PhysicsPreset, get_preset

USAGE_ERROR = 2


class UsageError(ValueError):
    """Bad input from the command line, reported as one line and exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(USAGE_ERROR)


def _whole_number(minimum: int) -> Callable[[str], int]:
    """An argparse type for whole numbers >= ``minimum``, with a message naming the rule."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = minimum - 1
        if value < minimum:
            raise argparse.ArgumentTypeError(
                f"must be a whole number >= {minimum}, got {text[:40]!r}"
            )
        return value

    return parse


_seed = _whole_number(0)
_positive_int = _whole_number(1)


def _concurrent_runs(text: str) -> int | None:
    """``auto`` (None: sized from the farm's CPUs) or a whole number >= 1."""
    from robofarm.coordinator.concurrency import parse_concurrent_runs

    try:
        return parse_concurrent_runs(text[:40])
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _positive_float(text: str) -> float:
    """A finite number > 0: ``inf`` (a trial that never ends) or ``nan`` is refused."""
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text[:40]!r}")
    return value


def read_genome(path: str) -> robot.Genome:
    """A genome from a file, or from standard input for ``-``; errors name the file."""
    try:
        if path == "-":
            text = sys.stdin.read()
        else:
            with open(path, encoding="utf-8") as handle:
                text = handle.read()
    except OSError as error:
        raise UsageError(f"{path}: cannot read ({error.strerror})") from None
    except UnicodeDecodeError:
        raise UsageError(f"{path}: not a UTF-8 text file") from None
    try:
        return robot.loads(text)
    except robot.GenomeError as error:
        name = "<stdin>" if path == "-" else path
        raise UsageError(f"{name}: {error}") from None


def _print_json(data: object) -> None:
    print(json.dumps(data, indent=2))


def cmd_genome_random(args: argparse.Namespace) -> int:
    genome = robot.random_genome(np.random.default_rng(args.seed))
    print(robot.dumps(genome, indent=2))
    return 0


def cmd_genome_mutate(args: argparse.Namespace) -> int:
    genome = read_genome(args.file)
    child = robot.mutate(genome, np.random.default_rng(args.seed))
    print(robot.dumps(child, indent=2))
    return 0


def cmd_mjcf(args: argparse.Namespace) -> int:
    from robofarm.worker.model import mjcf

    genome = read_genome(args.file)
    body = robot.develop(genome)
    if body.unbuilt:
        sys.stderr.write(f"robofarm mjcf: note: {robot.describe_unbuilt(body.unbuilt)}\n")
    sys.stdout.write(mjcf(body, get_preset(args.preset)))
    return 0


def read_params(text: str, expected: int) -> tuple[float, ...]:
    """Controller parameters given on the command line: a JSON list, or a file holding one
    (what a run's ``learned_params`` column or ``GET /runs/{id}/best`` gives back)."""
    source = text
    if not text.lstrip().startswith("["):
        try:
            with open(text, encoding="utf-8") as handle:
                source = handle.read()
        except OSError as error:
            raise UsageError(f"--params: {text}: cannot read ({error.strerror})") from None
    try:
        values = json.loads(source)
    except (ValueError, RecursionError):  # not JSON, an endless integer, nested too deep
        raise UsageError("--params: must be a JSON list of numbers") from None
    if not isinstance(values, list) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in values
    ):
        raise UsageError("--params: must be a JSON list of numbers")
    if len(values) != expected:
        raise UsageError(f"--params: this robot takes {expected} values, got {len(values)}")
    if not all(0.0 <= v <= 1.0 for v in values):
        raise UsageError("--params: every value must lie in [0, 1]")
    return tuple(float(v) for v in values)


def cmd_evaluate(args: argparse.Namespace) -> int:
    from robofarm.cli.evaluate import evaluate_command

    genome = read_genome(args.file)
    preset = get_preset(args.preset)
    if args.duration is not None:
        preset = preset.with_duration(args.duration)
    if args.terrain is not None:
        if preset.model == "v1" and args.terrain != "rough":
            raise UsageError(f"--terrain: {preset.name} has only its rough corridor")
        preset = preset.with_terrain(args.terrain)
    params = None
    if args.params is not None:
        params = read_params(args.params, len(robot.parameters(genome)))
    report = evaluate_command(
        genome,
        preset=preset,
        learn=args.learn,
        seed=args.seed,
        progress=not args.json,
        params=params,
    )
    if args.json:
        _print_json(report)
    else:
        print(report["text"])
    return 0


def _size(text: str) -> tuple[int, int]:
    """``--size WIDTHxHEIGHT``: even pixel counts (what H.264 in a browser needs)."""
    width, _, height = text.lower().partition("x")
    try:
        size = (int(width), int(height))
    except ValueError:
        size = (0, 0)
    if not all(16 <= n <= 4096 and n % 2 == 0 for n in size):
        raise argparse.ArgumentTypeError(
            f"must be WIDTHxHEIGHT in even pixels from 16 to 4096, like 640x480, got {text!r}"
        )
    return size


def _fps(text: str) -> float:
    value = _positive_float(text)
    if value < 1 or value > 120:
        raise argparse.ArgumentTypeError(f"must lie in [1, 120] frames per second, got {text!r}")
    return value


def _trial_preset(args: argparse.Namespace) -> PhysicsPreset:
    """``--preset``, ``--duration``, ``--terrain`` as ``evaluate`` reads them."""
    preset = get_preset(args.preset or "paper")
    if args.duration is not None:
        preset = preset.with_duration(args.duration)
    if args.terrain is not None:
        if preset.model == "v1" and args.terrain != "rough":
            raise UsageError(f"--terrain: {preset.name} has only its rough corridor")
        preset = preset.with_terrain(args.terrain)
    return preset


def cmd_render(args: argparse.Namespace) -> int:
    from robofarm.cli.render import RenderJob, render_command
    from robofarm.worker.render import View

    recorded = None
    if args.run is not None or args.robot is not None:
        if args.run is None or args.robot is None or args.file is not None:
            raise UsageError("--run, --robot: give both, and no GENOME file with them")
        for flag in ("preset", "duration", "terrain", "params"):
            if getattr(args, flag) is not None:
                raise UsageError(f"--{flag}: a stored robot renders with its run's own")
        from robofarm.coordinator.stored import load_stored

        trial, recorded = load_stored(args.db, args.run, args.robot)
        genome, params, preset = trial.genome, trial.params, trial.preset
    elif args.file is None:
        raise UsageError("GENOME: give a genome file (- for standard input), or --run and --robot")
    else:
        genome = read_genome(args.file)
        preset = _trial_preset(args)
        params = robot.parameters(genome)
        if args.params is not None:
            params = read_params(args.params, len(params))
    still = args.out if args.out is not None else None if args.video else "robot.png"
    width, height = args.size
    job = RenderJob(
        genome=genome,
        params=tuple(params),
        preset=preset,
        view=View(width=width, height=height, camera=args.camera, fps=args.fps),
        still=None if still is None else Path(still),
        video=None if args.video is None else Path(args.video),
        recorded=recorded,
    )
    report = render_command(job, progress=not args.json)
    if args.json:
        _print_json(report)
    else:
        print(report["text"])
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from robofarm.cli.view import view_command

    genome = read_genome(args.file)
    preset = _trial_preset(args)
    params = robot.parameters(genome)
    if args.params is not None:
        params = read_params(args.params, len(params))
    trials = view_command(genome, params=params, preset=preset)
    if trials:
        print(f"fitness: {trials[-1].fitness:.4f} m ({len(trials)} trials shown)")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    """Run the benchmark ``args.which`` names in ``robofarm.bench.BENCHMARKS``; print JSON."""
    from robofarm.bench import BENCHMARKS

    report = BENCHMARKS[args.which].run(args)
    if args.json:
        print(json.dumps(report))
    else:
        _print_json(report)
    return 0


def _sessions(url: str | None, *, create: bool) -> SessionFactory:
    """Sessions on the database at ``url``, migrated to the current schema.

    Only the commands that make runs (``create``: run, coordinator) may create a database;
    the others need one that exists, so a SQLite path that is not there is exit 2 naming
    it rather than a new empty file (see ``dbname.require_existing``). An existing database
    at an older revision is upgraded either way, as every robofarm process does.
    """
    from robofarm import db
    from robofarm.db.naming import require_existing

    if not create:
        require_existing(url)
    engine = db.make_engine(url)
    db.migrate(engine)
    return db.session_factory(engine)


def _existing_run(sessions: SessionFactory, run_id: int, url: str | None) -> RunRow:
    """The run's row, or exit 2 naming the database it is not in (a wrong ``--db`` is the
    likelier mistake than a wrong id)."""
    from robofarm import db
    from robofarm.db.naming import shown

    with sessions() as session:
        run = db.get_run(session, run_id)
    if run is None:
        raise UsageError(f"run {run_id}: no such run in {shown(url)}")
    return run


def _farm_options(args: argparse.Namespace) -> str:
    """The farm flags given (``--local``, ``--ray-address``), for a hint to resume with."""
    if args.local:
        return " --local"
    if args.ray_address:
        return f" --ray-address {shlex.quote(args.ray_address)}"
    return ""


def cmd_run(args: argparse.Namespace) -> int:
    from robofarm.coordinator.launch import create_run, make_config

    config = make_config(preset=args.preset, config_file=args.config, sets=args.set, seed=args.seed)
    from robofarm.db.naming import db_option  # only now: a rejected config needs no database

    sessions = _sessions(args.db, create=True)
    run_id = create_run(sessions, config=config, name=args.name)
    on_db = db_option(args.db)
    if args.queue_only:
        # A queued run is driven by whichever coordinator claims it, not by `resume`.
        sys.stderr.write(
            f"run {run_id} queued; a coordinator drives it: `robofarm coordinator{on_db}` "
            f"(or `robofarm serve{on_db}`)\n"
        )
        print(run_id)
        return 0
    sys.stderr.write(
        f"run {run_id} created; resume it with "
        f"`robofarm resume {run_id}{on_db}{_farm_options(args)}`\n"
    )
    return _drive_and_report(sessions, run_id, args)


def cmd_resume(args: argparse.Namespace) -> int:
    """Continue a run; what the database alone can answer (no such run, nothing left to
    do, another coordinator's live lease) is answered before Ray or the learner is loaded,
    since starting a farm to find that out takes seconds."""
    from robofarm import db

    sessions = _sessions(args.db, create=False)
    run = _existing_run(sessions, args.run, args.db)
    if run.status == "finished":
        sys.stderr.write(f"run {run.id}: already finished, nothing to resume\n")
        _print_summary(_finished_summary(sessions, run), json_output=args.json)
        return 0
    if run.status in db.TERMINAL_RUN_STATUSES:
        raise UsageError(f"run {run.id}: is {run.status}, nothing to resume")
    _refuse_other_physics(run)
    _await_lease(sessions, run, args)
    return _drive_and_report(sessions, run.id, args)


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
                f"{run.id}{db_option(args.db)}{_farm_options(args)} --wait`"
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


def _drive_and_report(sessions: SessionFactory, run_id: int, args: argparse.Namespace) -> int:
    from robofarm.coordinator.driving import drive

    summary = drive(
        sessions,
        run_id,
        local=args.local,
        ray_address=args.ray_address,
        progress=not args.json,
        lease_ttl=args.lease_ttl,
    )
    _print_summary(summary, json_output=args.json)
    return 0


def _print_summary(summary: dict[str, object], *, json_output: bool) -> None:
    if json_output:
        _print_json(summary)
    else:
        print(_summary_text(summary))


def cmd_coordinator(args: argparse.Namespace) -> int:
    """Drive runs, showing each: a bar per run on a terminal, else (a log, CI) a line per
    generation, so that a coordinator never stays silent for the minutes a run takes."""
    from tqdm import tqdm

    from robofarm.coordinator.driving import serve_runs

    bars = sys.stderr.isatty() and not args.json

    def log(message: str) -> None:
        tqdm.write(f"robofarm coordinator: {message}", file=sys.stderr)  # above any bars

    finished = serve_runs(
        _sessions(args.db, create=True),
        local=args.local,
        ray_address=args.ray_address,
        poll_seconds=args.poll,
        once=args.once,
        lease_ttl=args.lease_ttl,
        log=log,
        concurrent_runs=args.concurrent_runs,
        progress="bars" if bars else "lines",
    )
    if args.json:
        _print_json({"finished_runs": finished})
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    from pathlib import Path

    from robofarm.api.serve import api_token, auth_reads_from_env, serve

    token_file = Path(args.token_file) if args.token_file is not None else None
    return serve(
        token=api_token(token_file),
        auth_reads=args.auth_reads or auth_reads_from_env(),
        host=args.host,
        port=args.port,
        database_url=args.db,
        local=args.local,
        ray_address=args.ray_address,
        coordinator=not args.no_coordinator,
        poll_seconds=args.poll,
        lease_ttl=args.lease_ttl,
        concurrent_runs=args.concurrent_runs,
    )


def cmd_cancel(args: argparse.Namespace) -> int:
    from robofarm import db
    from robofarm.db.naming import shown

    sessions = _sessions(args.db, create=False)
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


def cmd_node(args: argparse.Namespace) -> int:
    from pathlib import Path

    from robofarm.coordinator import node
    from robofarm.coordinator.rayenv import shell_exports

    if args.role == "token":
        if args.out is None:
            print(node.new_token())
        else:
            node.write_token(Path(args.out))
            sys.stderr.write(f"wrote a new token to {args.out}; give every node and client it\n")
        return 0
    if args.role == "env":
        print(shell_exports())
        return 0
    serve_argv: list[str] | None = None
    runs: int | None = args.concurrent_runs
    if args.serve:
        if args.role != "head":
            raise UsageError("--serve: only the head runs the API and the coordinator")
        serve_argv = [sys.executable, "-m", "robofarm", "serve", "--host", args.api_host]
        serve_argv += ["--port", str(args.api_port)]
        serve_argv += ["--concurrent-runs", "auto" if runs is None else str(runs)]
        if args.db:
            serve_argv += ["--db", args.db]
    return node.run_node(
        head=args.role == "head",
        address=args.address or os.environ.get("RAY_ADDRESS"),
        port=args.port,
        num_cpus=args.num_cpus,
        node_ip_address=args.node_ip_address,
        temp_dir=args.temp_dir,
        serve_argv=serve_argv,
    )


def cmd_runs(args: argparse.Namespace) -> int:
    sessions = _sessions(args.db, create=False)
    from robofarm.coordinator.driving import runs_json, runs_table
    from robofarm.db.naming import db_option

    if args.json:
        _print_json(runs_json(sessions))
    else:
        print(runs_table(sessions, db_option=db_option(args.db)))
    return 0


def cmd_recheck(args: argparse.Namespace) -> int:
    sessions = _sessions(args.db, create=False)
    _existing_run(sessions, args.run, args.db)  # before loading the simulator
    from robofarm.experiments.recheck import recheck, recheck_text

    report = recheck(sessions, args.run, top=args.top, preset=args.preset, progress=not args.json)
    if args.json:
        _print_json(report)
    else:
        print(recheck_text(report))
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from robofarm.analysis import format_run_ids, parse_run_ids, write_report

    run_ids = None if args.runs is None else parse_run_ids(args.runs)
    by = None if args.by is None else [key.strip() for key in args.by.split(",") if key.strip()]
    report = write_report(
        url=args.db,
        out=args.out,
        run_ids=run_ids,
        study_id=args.study,
        by=by,
        band=args.band,
        force=args.force,
    )
    figures = sum(
        1 for p in report.files if p.suffix == ".svg" and p.name not in ("figure.svg", "budget.svg")
    )
    line = (
        f"wrote {report.out / 'summary.md'}, generations.csv, {figures} "
        f"SVG figures and the paper's four panels as figure.pdf, .png and .svg: "
        f"{report.runs} runs in {report.conditions} conditions"
    )
    if any(p.name == "posthoc.csv" for p in report.files):
        line += "; the paper's Table 1 (post-hoc learning) in summary.md and posthoc.csv"
    if any(p.name == "budget.svg" for p in report.files):
        line += "; the learning-budget study in summary.md and budget.pdf, .png and .svg"
    if report.in_progress:
        line += f" (still in progress: {format_run_ids(report.in_progress)})"
    if report.robots is not None:
        line += f"; the best robots at 0, 10 and 100 % of the search in {report.robots.name}"
    print(line)
    if report.robots_note is not None:
        sys.stderr.write(f"robofarm report: robots.png not drawn: {report.robots_note}\n")
    return 0


def _summary_text(summary: dict[str, object]) -> str:
    return (
        f"run {summary['run']} finished: generation {summary['generation']}, "
        f"{summary['evaluations']} evaluations, best so far {summary['best_so_far']:.4f} m"
    )


def _add_db(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--db",
        help="database URL (default: $ROBOFARM_DATABASE_URL or sqlite:///robofarm.sqlite)",
    )


def _add_farm(parser: argparse.ArgumentParser, *, json_summary: bool = True) -> None:
    parser.add_argument(
        "--ray-address", help="join this Ray cluster (default: $RAY_ADDRESS or a local Ray)"
    )
    parser.add_argument(
        "--local",
        action="store_true",
        help="evaluate on this machine without Ray, one robot at a time (in this process; "
        "robofarm serve: in one child process, so the API keeps its core)",
    )
    if json_summary:
        parser.add_argument("--json", action="store_true", help="print a JSON summary, no bar")
    parser.add_argument(
        "--lease-ttl",
        type=_positive_float,
        default=60.0,
        help="seconds after which a silent coordinator's run may be taken over (default 60)",
    )


def _add_polling(parser: argparse.ArgumentParser) -> None:
    """The flags of a long-lived coordinator (``robofarm coordinator`` and ``serve``)."""
    parser.add_argument(
        "--poll", type=_positive_float, default=5.0, help="seconds between looks for new runs"
    )
    _add_concurrent_runs(parser)


def _add_concurrent_runs(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--concurrent-runs",
        type=_concurrent_runs,
        default=None,
        metavar="auto|N",
        help=(
            "runs driven at once, sharing the farm's CPUs (default auto: as many as keep "
            "6 tasks a generation per CPU, at most 16; see docs/cluster.md)"
        ),
    )


def _add_trial(parser: argparse.ArgumentParser, presets: list[str]) -> None:
    """The flags that say which trial of a genome file: as ``evaluate`` takes them."""
    parser.add_argument("--preset", choices=presets, help="physics (default paper)")
    parser.add_argument("--duration", type=_positive_float, help="simulated seconds (30)")
    parser.add_argument("--terrain", choices=["rough", "flat"], help="the ground (rough)")
    parser.add_argument(
        "--params", help="controller parameters instead of the genome's own (as evaluate)"
    )


def _add_render(sub: argparse._SubParsersAction[_Parser], presets: list[str]) -> None:
    draw = sub.add_parser(
        "render",
        help="a still of a robot and a video of its gait (headless; prints the trial's fitness)",
    )
    draw.add_argument("file", nargs="?", help="genome JSON file, or - for standard input")
    _add_trial(draw, presets)
    draw.add_argument("--run", type=_positive_int, help="a stored robot's run (with --robot)")
    draw.add_argument("--robot", type=_seed, help="the stored robot's id, with its learned params")
    _add_db(draw)
    draw.add_argument("--out", help="the still, PNG (default robot.png when there is no --video)")
    draw.add_argument("--video", help="the gait over the whole trial, H.264 MP4")
    draw.add_argument("--fps", type=_fps, default=30.0, help="video frames per second (30)")
    draw.add_argument("--size", type=_size, default=(640, 480), help="WIDTHxHEIGHT (640x480)")
    draw.add_argument(
        "--camera",
        choices=["track", "side", "top"],
        default="track",
        help="track: follows the core; side, top: fixed, framing the whole walk",
    )
    draw.add_argument("--json", action="store_true", help="print one JSON object, no bar")
    draw.set_defaults(func=cmd_render)

    view = sub.add_parser(
        "view", help="MuJoCo's interactive viewer with the controller running (needs a display)"
    )
    view.add_argument("file", help="genome JSON file, or - for standard input")
    _add_trial(view, presets)
    view.set_defaults(func=cmd_view)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="robofarm", description=__doc__.splitlines()[0] if __doc__ else None)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    genome = sub.add_parser("genome", help="make and change genomes (robofarm.genome/1 JSON)")
    gsub = genome.add_subparsers(dest="genome_command", required=True, parser_class=_Parser)
    rnd = gsub.add_parser("random", help="a random genome of 15-20 modules")
    rnd.add_argument("--seed", type=_seed, required=True)
    rnd.set_defaults(func=cmd_genome_random)
    mut = gsub.add_parser("mutate", help="one mutation of a genome file")
    mut.add_argument("file", help="genome JSON file, or - for standard input")
    mut.add_argument("--seed", type=_seed, required=True)
    mut.set_defaults(func=cmd_genome_mutate)

    presets = sorted(PRESETS)
    mj = sub.add_parser("mjcf", help="MJCF of a genome on the terrain, for MuJoCo's viewer")
    mj.add_argument("file", help="genome JSON file, or - for standard input")
    mj.add_argument("--preset", choices=presets, default="paper")
    mj.set_defaults(func=cmd_mjcf)

    ev = sub.add_parser("evaluate", help="simulate a genome (optionally learning first)")
    ev.add_argument("file", help="genome JSON file, or - for standard input")
    ev.add_argument("--preset", choices=presets, default="paper")
    ev.add_argument("--learn", type=_positive_int, default=1, help="BO samples (1 = no learning)")
    ev.add_argument("--seed", type=_seed, default=0, help="seed of the learner")
    ev.add_argument("--duration", type=_positive_float, help="simulated seconds (default 30)")
    ev.add_argument(
        "--terrain",
        choices=["rough", "flat"],
        help="the paper's rough corridor (default) or its flat strip, where a 30-s walk is "
        "far less chaotic",
    )
    ev.add_argument(
        "--params",
        help="controller parameters instead of the genome's own: a JSON list or a file of one "
        "(a robot's learned_params, to re-evaluate a winner under another preset)",
    )
    ev.add_argument("--json", action="store_true", help="print one JSON object")
    ev.set_defaults(func=cmd_evaluate)

    _add_render(sub, presets)

    run = sub.add_parser("run", help="create a run and drive it to its end")
    run.add_argument("--preset", choices=["quick", "paper"], default="quick")
    run.add_argument("--config", help="JSON file of config keys (over the preset)")
    run.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key"
    )
    run.add_argument("--seed", type=_seed)
    run.add_argument("--name", help="a label for the run")
    run.add_argument(
        "--queue-only", action="store_true", help="only create the run (status queued)"
    )
    _add_db(run)
    _add_farm(run)
    run.set_defaults(func=cmd_run)

    resume = sub.add_parser("resume", help="continue a run from the database")
    resume.add_argument("run", type=_seed, help="run id")
    resume.add_argument(
        "--wait",
        action="store_true",
        help="if another coordinator holds the run, wait until its lease expires",
    )
    _add_db(resume)
    _add_farm(resume)
    resume.set_defaults(func=cmd_resume)

    daemon = sub.add_parser(
        "coordinator", help="drive queued and abandoned runs from the database, one by one"
    )
    daemon.add_argument("--once", action="store_true", help="return when no run is left to claim")
    _add_polling(daemon)
    _add_db(daemon)
    _add_farm(daemon)
    daemon.set_defaults(func=cmd_coordinator)

    srv = sub.add_parser(
        "serve", help="the REST API (uvicorn), with a coordinator driving the runs it queues"
    )
    srv.add_argument(
        "--host", default="127.0.0.1", help="address to listen on (0.0.0.0: every interface)"
    )
    srv.add_argument("--port", type=_positive_int, default=8000, help="TCP port (default 8000)")
    _add_db(srv)
    _add_farm(srv, json_summary=False)
    srv.add_argument("--no-coordinator", action="store_true", help="only the API: runs stay queued")
    srv.add_argument(
        "--token-file",
        metavar="PATH",
        help="file holding the API token (else $ROBOFARM_API_TOKEN or "
        "$ROBOFARM_API_TOKEN_FILE); required off loopback; changes need it as a bearer token",
    )
    srv.add_argument(
        "--auth-reads",
        action="store_true",
        help="reads need the token too (or ROBOFARM_API_AUTH_READS=1)",
    )
    _add_polling(srv)
    srv.set_defaults(func=cmd_serve)

    cancel = sub.add_parser("cancel", help="cancel a run (its coordinator stops its tasks)")
    cancel.add_argument("run", type=_seed, help="run id")
    _add_db(cancel)
    cancel.set_defaults(func=cmd_cancel)

    runs = sub.add_parser("runs", help="list the runs in the database")
    _add_db(runs)
    runs.add_argument(
        "--json",
        action="store_true",
        help="print a JSON list of the runs, each with its stack, fingerprint and waiting note",
    )
    runs.set_defaults(func=cmd_runs)

    check = sub.add_parser(
        "recheck",
        help="run a run's best robots again with their learned controllers: under its own "
        "physics (must give the recorded fitness back) and under a reference preset",
    )
    check.add_argument("run", type=_positive_int, help="run id")
    check.add_argument("--top", type=_positive_int, default=10, help="how many (default 10)")
    check.add_argument("--preset", choices=presets, default="paper", help="the reference")
    check.add_argument("--json", action="store_true", help="print one JSON object")
    _add_db(check)
    check.set_defaults(func=cmd_recheck)

    from robofarm.cli.study import add_study_parser

    add_study_parser(
        sub,
        add_db=_add_db,
        add_farm=_add_farm,
        add_concurrency=_add_concurrent_runs,
        study_id=_positive_int,
    )

    from robofarm.cli.posthoc import add_posthoc_parser

    add_posthoc_parser(sub, add_db=_add_db, add_farm=_add_farm, positive=_positive_int, seed=_seed)
    from robofarm.cli.budget import add_budget_parser

    add_budget_parser(
        sub,
        add_db=_add_db,
        add_farm=_add_farm,
        positive=_positive_int,
        seed=_seed,
        positive_float=_positive_float,
    )

    report = sub.add_parser(
        "report", help="compare the runs' conditions: summary.md, generations.csv, SVG figures"
    )
    report.add_argument("--runs", help="run ids like 1,2,5-9 (default: every run)")
    report.add_argument("--study", type=_positive_int, help="a study's runs (with --runs: of it)")
    report.add_argument(
        "--by",
        metavar="KEY[,KEY]",
        help="config keys that make the conditions (default: the studies' factors, else "
        "the keys that differ, budget keys aside)",
    )
    report.add_argument(
        "--band",
        choices=["std", "ci"],
        default="std",
        help="the figure's spread: standard deviation (the paper's, default) or 95 %% CI",
    )
    report.add_argument("--out", default="report", help="directory to write (default report/)")
    report.add_argument(
        "--force",
        action="store_true",
        help="write into a non-empty --out (only the report's own files are replaced)",
    )
    _add_db(report)
    report.set_defaults(func=cmd_report)

    node = sub.add_parser(
        "node",
        help="start this machine's part of a farm (ray start with token auth), or make a token",
    )
    node.add_argument(
        "role",
        choices=["head", "worker", "token", "env"],
        help="head: Ray head (and --serve: API + coordinator); worker: join --address; "
        "token: a new cluster token; env: the Ray settings robofarm uses, as export lines",
    )
    node.add_argument("--address", help="worker: the head's HOST:PORT (default $RAY_ADDRESS)")
    node.add_argument("--port", type=_positive_int, default=6379, help="head: GCS port (6379)")
    node.add_argument("--num-cpus", type=_positive_int, help="CPUs this node offers (all)")
    node.add_argument("--node-ip-address", help="the IP other nodes reach this one at")
    node.add_argument("--temp-dir", help="Ray's session and log directory")
    node.add_argument("--serve", action="store_true", help="head: also run `robofarm serve`")
    node.add_argument("--api-host", default="127.0.0.1", help="--serve: API bind address")
    node.add_argument("--api-port", type=_positive_int, default=8000, help="--serve: API port")
    node.add_argument(
        "--concurrent-runs",
        type=_concurrent_runs,
        default=None,
        metavar="auto|N",
        help="--serve: runs driven at once (default auto)",
    )
    node.add_argument("--out", help="token: write it to this new file (mode 0600)")
    _add_db(node)
    node.set_defaults(func=cmd_node)

    from robofarm.bench import BENCHMARKS

    bench = sub.add_parser(
        "bench",
        help="benchmarks (print JSON)",
        description="benchmarks; each prints its report as JSON:\n\n"
        + "\n".join(f"  {b.name:<16} {b.help}" for b in BENCHMARKS.values()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    bench.add_argument("which", choices=list(BENCHMARKS), help="the benchmark (listed above)")
    bench.add_argument(
        "--genomes",
        nargs="+",
        default=[],
        metavar="GENOME",
        help="model, paper: genome files to check against the paper's own code",
    )
    bench.add_argument(
        "--reference",
        default="../shared/reference",
        help="model, paper: the paper reference harness (its paper-model and paper-eval)",
    )
    bench.add_argument(
        "--duration",
        type=_positive_float,
        help="paper, learn-reference: simulated seconds (default 30)",
    )
    bench.add_argument(
        "--replay",
        action="store_true",
        help="paper: also replay the paper's own compiled model in this MuJoCo (the floor)",
    )
    bench.add_argument("--json", action="store_true", help="one line of JSON")
    bench.add_argument("--repeats", type=_positive_int, default=5)
    bench.add_argument(
        "--robots",
        type=_positive_int,
        help="fidelity: random robots (default 100); learn-reference: robots (default 20)",
    )
    bench.add_argument("--seed", type=_seed, default=0)
    bench.add_argument(
        "--realisations",
        type=_positive_int,
        default=1,
        help="fidelity: also run every preset from K start offsets and average (default 1)",
    )
    bench.add_argument(
        "--quick",
        action="store_true",
        help="coordinator: time the worker on 5 samples, scaled; farm: a tiny run",
    )
    bench.add_argument(
        "--reference-python",
        help="learn-reference: the reference venv's Python, with bayes_opt 1.4.3 (default: "
        "the one /work/shared/reference/setup builds)",
    )
    bench.add_argument(
        "--first-robot",
        type=_seed,
        default=1,
        help="learn-reference: the robots are `genome random --seed N` from N = this on",
    )
    bench.add_argument(
        "--bo-seeds",
        type=_positive_int,
        default=3,
        help="learn-reference: learning seeds per robot on each side (at least 2; default 3)",
    )
    bench.add_argument(
        "--preset", choices=presets, help="learn-reference: the physics (default fast)"
    )
    bench.add_argument(
        "--budget",
        type=_positive_int,
        default=30,
        help="learn-reference: samples per learning run (at least 2; default 30)",
    )
    bench.add_argument(
        "--workers",
        type=_positive_int,
        default=1,
        help="learn-reference: processes, each with its own bayes_opt process (default 1)",
    )
    bench.set_defaults(func=cmd_bench)
    return parser


def _stopped_text(stop: Stopped, args: argparse.Namespace) -> str:
    """The one line a stop by a signal ends with: the signal, and how to carry on the runs
    it left (each lease is released, so at once), with the ``--db`` and farm flags given."""
    from robofarm.db.naming import db_option

    line = f"robofarm: stopped by {stop.name}"
    flags = db_option(args.db) + _farm_options(args)
    if len(stop.runs) == 1:
        line += f"; run {stop.runs[0]} is resumable: `robofarm resume {stop.runs[0]}{flags}`"
    elif stop.runs:
        ids = ", ".join(str(run) for run in stop.runs)
        line += f"; runs {ids} are resumable: `robofarm coordinator{flags}`"
    return line


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result: int = args.func(args)
    except (UsageError, robot.GenomeError, ValueError) as error:
        sys.stderr.write(f"robofarm: error: {error}\n")
        return USAGE_ERROR
    except OperationalError as error:
        reason = str(error.orig).strip().splitlines()[0] if error.orig else str(error)
        sys.stderr.write(f"robofarm: error: database: {reason}\n")
        return 1
    except DatabaseError as error:  # not a database at all (a corrupted or foreign file)
        from robofarm.db.naming import shown

        reason = str(error.orig).strip().splitlines()[0] if error.orig else str(error)
        url = shown(getattr(args, "db", None))
        sys.stderr.write(f"robofarm: error: database {url}: {reason}\n")
        return USAGE_ERROR
    except RunCancelled as error:
        sys.stderr.write(f"robofarm: {error}\n")
        return 0
    except TransientError as error:  # the database stayed down past every retry
        sys.stderr.write(f"robofarm: error: {str(error).splitlines()[0]}\n")
        return 1
    except (LeaseError, FarmError) as error:  # a state of the run or the farm, not a bug
        sys.stderr.write(f"robofarm: error: {error}\n")
        return 1
    except Stopped as stop:  # SIGINT or SIGTERM while driving: leases released, Ray shut down
        sys.stderr.write(_stopped_text(stop, args) + "\n")
        return 128 + stop.signum
    except KeyboardInterrupt:
        signum = received() or signal.SIGINT
        sys.stderr.write(f"robofarm: stopped by {signal.Signals(signum).name}\n")
        return 128 + signum
    except BrokenPipeError:
        return 0
    return result
