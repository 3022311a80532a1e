"""``robofarm evaluate``: the command and its flags (the trial itself: ``cli.evaluation``)."""

from __future__ import annotations

import argparse

from robofarm.cli.common import (
    Subparsers,
    UsageError,
    positive_int,
    print_json,
    read_genome,
    read_params,
    seed_number,
    trial_seconds,
    wants_bar,
)


def cmd_evaluate(args: argparse.Namespace) -> int:
    from robofarm import robot
    from robofarm.cli.evaluation import evaluate_command
    from robofarm.worker.presets import get_preset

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
        progress=wants_bar(args),
        params=params,
    )
    if args.json:
        print_json(report)
    else:
        print(report["text"])
    return 0


def add_parsers(sub: Subparsers) -> None:
    """``evaluate``."""
    from robofarm.worker.presets import MAX_TRIAL_SECONDS, PRESETS

    presets = sorted(PRESETS)
    ev = sub.add_parser("evaluate", help="simulate a genome (optionally learning first)")
    ev.add_argument("file", help="genome JSON file, or - for standard input")
    ev.add_argument(
        "--preset",
        choices=presets,
        default="paper",
        help="the physics preset (default %(default)s, the paper's model; robofarm run "
        "defaults to quick, in fast physics)",
    )
    ev.add_argument(
        "--learn",
        type=positive_int,
        default=1,
        help="BO samples (default %(default)s: no learning)",
    )
    ev.add_argument("--seed", type=seed_number, default=0, help="seed of the learner")
    ev.add_argument(
        "--duration",
        type=trial_seconds,
        help=f"simulated seconds, at most {MAX_TRIAL_SECONDS:g} (default: the preset's, 30)",
    )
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
