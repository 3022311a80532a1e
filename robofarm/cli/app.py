"""robofarm: the one command in front of every component.

Bad input of any kind (a flag, a file, a genome) ends with exit code 2 and a single line
naming what to fix; a traceback here would mean a bug in robofarm, not in the user's input.
Each command group registers its own parser (``add_parsers`` of its module); this module
only assembles them and maps the errors every command may meet to exit codes.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
from collections.abc import Sequence

from robofarm.cli.common import USAGE_ERROR, Parser, add_commands, stopped_text

GROUPS: dict[str, tuple[str, ...]] = {
    "genome": ("genome", "mjcf"),
    "evaluate": ("evaluate",),
    "render": ("render",),
    "export": ("export",),
    "view": ("view",),
    "runs": ("run", "resume", "coordinator", "cancel", "runs"),
    "config": ("config",),
    "serve": ("serve",),
    "report": ("recheck", "report"),
    "study": ("study",),
    "posthoc": ("posthoc", "job"),
    "budget": ("budget-study", "budget-report"),
    "node": ("node",),
    "slurm": ("slurm", "slurm-drive"),
    "bench": ("bench",),
}
"""Each command group's module under ``robofarm.cli`` and the commands its ``add_parsers``
registers, in the order ``robofarm --help`` lists them. A command given on the command line
loads its own group only: ``robofarm runs`` answers without importing the other fourteen
(tests/cli/test_cli_usage.py keeps this table equal to what the modules register)."""

DESCRIPTION = (
    "Co-evolve modular robots in MuJoCo: make and evaluate genomes, run and watch "
    "evolutions and studies, serve the API. `robofarm COMMAND --help` says more."
)
"""The top-level help's description: plain text (the module docstring is for readers of
the code, and its reST markup would show as is in a terminal)."""


def version_text() -> str:
    """robofarm's version and the MuJoCo it is locked to (its one exact pin, the physics
    every result depends on), and the MuJoCo installed here when that differs. Read from
    the installed packages' metadata: nothing is imported, so it answers at once."""
    from importlib import metadata

    from packaging.requirements import Requirement

    def installed(name: str) -> str | None:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return None

    locked = next(
        (
            str(requirement.specifier).removeprefix("==")
            for requirement in map(Requirement, metadata.requires("robofarm") or [])
            if requirement.name == "mujoco" and requirement.marker is None
        ),
        None,
    )
    here = installed("mujoco")
    text = f"robofarm {installed('robofarm') or 'unknown'}, MuJoCo {locked or 'unpinned'} (locked)"
    if here != locked:
        text += f", MuJoCo {here or 'not'} installed"
    return text


class _Version(argparse.Action):
    """``--version``, with its text worked out only when asked for."""

    def __init__(self, option_strings: list[str], dest: str, **kwargs: object) -> None:
        super().__init__(option_strings, dest, nargs=0, help=kwargs.get("help"))  # type: ignore[arg-type]

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> None:
        print(version_text())
        parser.exit()


def build_parser(command: str | None = None) -> Parser:
    """The command line: every group's subcommands under one parser, or, for ``command``
    (a word of ``GROUPS``), only its group's, which parse that command the same way."""
    parser = Parser(prog="robofarm", description=DESCRIPTION)
    parser.add_argument(
        "--version",
        action=_Version,
        dest=argparse.SUPPRESS,
        help="print robofarm's version and the MuJoCo version it is locked to, and exit",
    )
    sub = add_commands(parser)
    for module, commands in GROUPS.items():
        if command is None or command in commands:
            importlib.import_module(f"robofarm.cli.{module}").add_parsers(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    words = list(sys.argv[1:] if argv is None else argv)
    known = {command for commands in GROUPS.values() for command in commands}
    parser = build_parser(words[0] if words and words[0] in known else None)
    args = parser.parse_args(words)
    from sqlalchemy.exc import DatabaseError, OperationalError

    from robofarm.coordinator.errors import FarmError, LeaseError, RunCancelled
    from robofarm.coordinator.stopping import Stopped, received
    from robofarm.db.errors import TransientError

    try:
        result: int = args.func(args)
    except ValueError as error:  # UsageError, a GenomeError, a config's ValidationError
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
        sys.stderr.write(stopped_text(stop, args) + "\n")
        return 128 + stop.signum
    except KeyboardInterrupt:
        signum = received() or signal.SIGINT
        sys.stderr.write(f"robofarm: stopped by {signal.Signals(signum).name}\n")
        return 128 + signum
    except BrokenPipeError:
        return 0
    return result
