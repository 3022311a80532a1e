"""``robofarm view``: the command and its flags (the viewer: ``cli.viewer``)."""

from __future__ import annotations

import argparse

from robofarm.cli.common import Subparsers, add_trial, read_genome, read_params, trial_preset


def cmd_view(args: argparse.Namespace) -> int:
    from robofarm import robot
    from robofarm.cli.viewer import view_command

    genome = read_genome(args.file)
    preset = trial_preset(args)
    params = robot.parameters(genome)
    if args.params is not None:
        params = read_params(args.params, len(params))
    trials = view_command(genome, params=params, preset=preset)
    if trials:
        print(f"fitness: {trials[-1].fitness:.4f} m ({len(trials)} trials shown)")
    return 0


def add_parsers(sub: Subparsers) -> None:
    """``view``."""
    from robofarm.worker.presets import PRESETS

    presets = sorted(PRESETS)
    view = sub.add_parser(
        "view", help="MuJoCo's interactive viewer with the controller running (needs a display)"
    )
    view.add_argument("file", help="genome JSON file, or - for standard input")
    add_trial(view, presets)
    view.set_defaults(func=cmd_view)
