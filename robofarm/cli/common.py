"""What every command shares: the parser that exits 2 with one line, argument types that
name their rule, reading genomes and controller parameters, opening the database, and the
flags several commands take.

Imports nothing heavy at module level: ``robofarm --help`` and a rejected flag answer at once.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn, TypeAlias

if TYPE_CHECKING:
    from sqlalchemy import Engine

    from robofarm import robot
    from robofarm.coordinator.stopping import Stopped
    from robofarm.db import RunRow, SessionFactory
    from robofarm.worker.presets import PhysicsPreset

USAGE_ERROR = 2


class UsageError(ValueError):
    """Bad input from the command line, reported as one line and exit code 2."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(USAGE_ERROR)


# A string: argparse's action is generic to type checkers only, not at run time.
Subparsers: TypeAlias = "argparse._SubParsersAction[Parser]"


def add_commands(parser: argparse.ArgumentParser) -> Subparsers:
    """The subcommands of ``parser`` (the top level or a group such as ``genome``).

    Given without one, the command prints its own usage with the list of its subcommands
    and exits 2: argparse's required subparsers would only say that an internal variable
    (``genome_command``) is missing, which tells the user neither the word nor the choices.
    """
    sub = parser.add_subparsers(title="commands", metavar="COMMAND", parser_class=Parser)
    parser.set_defaults(func=lambda _args: show_usage(parser))
    return sub


def show_usage(parser: argparse.ArgumentParser) -> int:
    """``parser``'s help on standard error, and the exit code of a usage error."""
    parser.print_help(sys.stderr)
    return USAGE_ERROR


def whole_number(minimum: int) -> Callable[[str], int]:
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


seed_number = whole_number(0)
positive_int = whole_number(1)


def concurrent_runs(text: str) -> int | None:
    """``auto`` (None: sized from the farm's CPUs) or a whole number >= 1."""
    from robofarm.coordinator.concurrency import parse_concurrent_runs

    try:
        return parse_concurrent_runs(text[:40])
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def positive_float(text: str) -> float:
    """A finite number > 0: ``inf`` (a trial that never ends) or ``nan`` is refused."""
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text[:40]!r}")
    return value


def trial_seconds(text: str) -> float:
    """A trial's ``--duration``: a finite number of seconds > 0, at most what a run's config
    allows (``MAX_TRIAL_SECONDS``), so that ``1e300`` is refused with the rule, not
    simulated until the machine is switched off."""
    from robofarm.worker.presets import MAX_TRIAL_SECONDS

    value = positive_float(text)
    if value > MAX_TRIAL_SECONDS:
        raise argparse.ArgumentTypeError(
            f"must be at most {MAX_TRIAL_SECONDS:g} simulated seconds (as a run's duration), "
            f"got {text[:40]!r}"
        )
    return value


def read_genome(path: str) -> robot.Genome:
    """A genome from a file, or from standard input for ``-``; errors name the file."""
    from robofarm import robot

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


def output_file(path: str, *, flag: str, force: bool) -> Path:
    """Where a command may write its output: ``path``, unless a file is there already and
    ``--force`` was not given (exit 2 naming both), since an image, video or genome written
    over is lost without a trace."""
    target = Path(path)
    if not force and (target.exists() or target.is_symlink()):
        raise UsageError(f"{flag}: {path} exists; add --force to overwrite it")
    return target


def add_force(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--force", action="store_true", help="overwrite output files that exist (default: refuse)"
    )


def wants_bar(args: argparse.Namespace) -> bool:
    """Whether a command shows a progress bar: only on a terminal, and not with ``--json``.
    Off a terminal tqdm's carriage-return redraws would reach a log or CI as one endless
    line; a command's result (or its line a generation) says enough there."""
    return not getattr(args, "json", False) and sys.stderr.isatty()


def print_json(data: object) -> None:
    print(json.dumps(data, indent=2))


def engine_for(url: str | None, *, create: bool) -> Engine:
    """An engine on the database at ``url``, migrated to the current schema, for the reads
    that need no ORM session (``robofarm runs``); the rules of ``sessions_for``."""
    from robofarm import db
    from robofarm.db.naming import require_existing

    if not create:
        require_existing(url)
    engine = db.make_engine(url)
    db.migrate(engine)
    return engine


def sessions_for(url: str | None, *, create: bool) -> SessionFactory:
    """Sessions on the database at ``url``, migrated to the current schema.

    Only the commands that make runs (``create``: run, coordinator) may create a database;
    the others need one that exists, so a SQLite path that is not there is exit 2 naming
    it rather than a new empty file (see ``dbname.require_existing``). An existing database
    at an older revision is upgraded either way, as every robofarm process does.
    """
    from robofarm import db

    return db.session_factory(engine_for(url, create=create))


def existing_run(sessions: SessionFactory, run_id: int, url: str | None) -> RunRow:
    """The run's row, or exit 2 naming the database it is not in (a wrong ``--db`` is the
    likelier mistake than a wrong id)."""
    from robofarm import db
    from robofarm.db.naming import shown

    with sessions() as session:
        run = db.get_run(session, run_id)
    if run is None:
        raise UsageError(f"run {run_id}: no such run in {shown(url)}")
    return run


def farm_options(args: argparse.Namespace) -> str:
    """The farm flags given (``--local``, ``--ray-address``), for a hint to resume with."""
    if args.local:
        return " --local"
    if args.ray_address:
        return f" --ray-address {shlex.quote(args.ray_address)}"
    return ""


def trial_preset(args: argparse.Namespace) -> PhysicsPreset:
    """``--preset``, ``--duration``, ``--terrain`` as ``evaluate`` reads them."""
    from robofarm.worker.presets import get_preset

    preset = get_preset(args.preset or "paper")
    if args.duration is not None:
        preset = preset.with_duration(args.duration)
    if args.terrain is not None:
        if preset.model == "v1" and args.terrain != "rough":
            raise UsageError(f"--terrain: {preset.name} has only its rough corridor")
        preset = preset.with_terrain(args.terrain)
    return preset


def add_db(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--db",
        help="database URL (default: $ROBOFARM_DATABASE_URL or sqlite:///robofarm.sqlite)",
    )


def add_farm(parser: argparse.ArgumentParser, *, json_summary: bool = True) -> None:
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
        parser.add_argument(
            "--json",
            action="store_true",
            help="print a JSON summary, no bar (off a terminal a line a generation still goes "
            "to standard error)",
        )
    parser.add_argument(
        "--lease-ttl",
        type=positive_float,
        default=60.0,
        help="seconds after which a silent coordinator's run may be taken over (default 60)",
    )


def add_polling(parser: argparse.ArgumentParser) -> None:
    """The flags of a long-lived coordinator (``robofarm coordinator`` and ``serve``)."""
    parser.add_argument(
        "--poll",
        type=positive_float,
        default=5.0,
        help="seconds between looks for new runs (default %(default)g)",
    )
    add_concurrent_runs(parser)


def add_concurrent_runs(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--concurrent-runs",
        type=concurrent_runs,
        default=None,
        metavar="auto|N",
        help=(
            "runs driven at once, sharing the farm's CPUs (default auto: as many as keep "
            "6 tasks a generation per CPU, at most 16; see docs/cluster.md)"
        ),
    )


def add_trial(parser: argparse.ArgumentParser, presets: list[str]) -> None:
    """The flags that say which trial of a genome file: as ``evaluate`` takes them."""
    from robofarm.worker.presets import MAX_TRIAL_SECONDS

    parser.add_argument(
        "--preset",
        choices=presets,
        help="the physics preset (default paper, the paper's model; robofarm run "
        "defaults to quick, in fast physics)",
    )
    parser.add_argument(
        "--duration",
        type=trial_seconds,
        help=f"simulated seconds, at most {MAX_TRIAL_SECONDS:g} (default: the preset's, 30)",
    )
    parser.add_argument("--terrain", choices=["rough", "flat"], help="the ground (rough)")
    parser.add_argument(
        "--params", help="controller parameters instead of the genome's own (as evaluate)"
    )


def stopped_text(stop: Stopped, args: argparse.Namespace) -> str:
    """The one line a stop by a signal ends with: the signal, and how to carry on the runs
    it left (each lease is released, so at once), with the ``--db`` and farm flags given."""
    from robofarm.db.naming import db_option

    line = f"robofarm: stopped by {stop.name}"
    flags = db_option(args.db) + farm_options(args)
    if len(stop.runs) == 1:
        line += f"; run {stop.runs[0]} is resumable: `robofarm resume {stop.runs[0]}{flags}`"
    elif stop.runs:
        ids = ", ".join(str(run) for run in stop.runs)
        line += f"; runs {ids} are resumable: `robofarm coordinator{flags}`"
    return line
