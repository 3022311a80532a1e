"""``robofarm genome`` and ``robofarm mjcf``: making, changing and exporting genomes."""

from __future__ import annotations

import argparse
import sys

from robofarm.cli.common import Subparsers, add_commands, read_genome, seed_number


def cmd_genome_random(args: argparse.Namespace) -> int:
    import numpy as np

    from robofarm import robot

    genome = robot.random_genome(np.random.default_rng(args.seed))
    print(robot.dumps(genome, indent=2))
    return 0


def cmd_genome_mutate(args: argparse.Namespace) -> int:
    import numpy as np

    from robofarm import robot

    genome = read_genome(args.file)
    child = robot.mutate(genome, np.random.default_rng(args.seed))
    print(robot.dumps(child, indent=2))
    return 0


def cmd_mjcf(args: argparse.Namespace) -> int:
    from robofarm import robot
    from robofarm.worker.model import mjcf
    from robofarm.worker.presets import get_preset

    genome = read_genome(args.file)
    body = robot.develop(genome)
    if body.unbuilt:
        sys.stderr.write(f"robofarm mjcf: note: {robot.describe_unbuilt(body.unbuilt)}\n")
    sys.stdout.write(mjcf(body, get_preset(args.preset)))
    return 0


def add_parsers(sub: Subparsers) -> None:
    """``genome random``, ``genome mutate`` and ``mjcf``."""
    genome = sub.add_parser(
        "genome",
        help="make and change genomes (robofarm.genome/1 JSON)",
        description="Make and change genomes (robofarm.genome/1 JSON).",
    )
    gsub = add_commands(genome)
    rnd = gsub.add_parser("random", help="a random genome of 15-20 modules")
    rnd.add_argument("--seed", type=seed_number, required=True)
    rnd.set_defaults(func=cmd_genome_random)
    mut = gsub.add_parser("mutate", help="one mutation of a genome file")
    mut.add_argument("file", help="genome JSON file, or - for standard input")
    mut.add_argument("--seed", type=seed_number, required=True)
    mut.set_defaults(func=cmd_genome_mutate)

    from robofarm.worker.presets import PRESETS

    presets = sorted(PRESETS)
    mj = sub.add_parser("mjcf", help="MJCF of a genome on the terrain, for MuJoCo's viewer")
    mj.add_argument("file", help="genome JSON file, or - for standard input")
    mj.add_argument(
        "--preset",
        choices=presets,
        default="paper",
        help="the physics preset (default %(default)s)",
    )
    mj.set_defaults(func=cmd_mjcf)
