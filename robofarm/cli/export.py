"""``robofarm export RUN ROBOT``: a stored robot as a genome file that ``robofarm evaluate``
(and ``render``, ``view``) reads, its learned controller written into its hinges.

The file holds the very parameters the run recorded, so ``evaluate`` under the run's
physics (printed with the file) scores the robot's recorded fitness again, exactly: the
way to take a winner out of the database and look at it, share it or try it elsewhere.
"""

from __future__ import annotations

import argparse
import shlex
import sys

from robofarm.cli.common import (
    Subparsers,
    UsageError,
    add_db,
    add_force,
    output_file,
    positive_int,
    seed_number,
)

_FLAGS = {"--run: ": "RUN: ", "--robot: ": "ROBOT: "}
"""``load_stored`` names ``render``'s flags; here the same values are positional."""


def cmd_export(args: argparse.Namespace) -> int:
    from robofarm import robot
    from robofarm.coordinator.stored import load_stored

    target = None if args.out is None else output_file(args.out, flag="--out", force=args.force)
    try:
        trial, recorded = load_stored(args.db, args.run, args.robot)
    except ValueError as error:
        message = str(error)
        for flag, name in _FLAGS.items():
            message = message.replace(flag, name, 1) if message.startswith(flag) else message
        raise UsageError(message) from None
    genome = robot.with_parameters(trial.genome, list(trial.params))
    text = robot.dumps(genome, indent=2) + "\n"
    preset = trial.preset
    where = "-" if target is None else shlex.quote(str(target))
    controller = "its learned controller" if trial.learned else "its genome's own controller"
    fitness = "no recorded fitness" if recorded is None else f"fitness {recorded!r} m"
    sys.stderr.write(
        f"robot {args.robot} of run {args.run} with {controller} ({fitness}); scored again by "
        f"`robofarm evaluate {where} --preset {preset.name} --duration {preset.duration:g} "
        f"--terrain {preset.terrain}`\n"
    )
    if target is None:
        sys.stdout.write(text)
    else:
        target.write_text(text, encoding="utf-8")
    return 0


def add_parsers(sub: Subparsers) -> None:
    """``export``."""
    export = sub.add_parser(
        "export",
        help="a stored robot as a genome file with its learned controller, which evaluate, "
        "render and view read",
    )
    export.add_argument("run", type=positive_int, help="the run's id")
    export.add_argument("robot", type=seed_number, help="the robot's id in the run")
    export.add_argument("--out", help="write the genome to this file (default: standard output)")
    add_force(export)
    add_db(export)
    export.set_defaults(func=cmd_export)
