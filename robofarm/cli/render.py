"""``robofarm render``: the command and its flags (the drawing: ``cli.rendering``)."""

from __future__ import annotations

import argparse

from robofarm.cli.common import (
    Subparsers,
    UsageError,
    add_db,
    add_force,
    add_trial,
    output_file,
    positive_float,
    positive_int,
    print_json,
    read_genome,
    read_params,
    seed_number,
    trial_preset,
    wants_bar,
)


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
    value = positive_float(text)
    if value < 1 or value > 120:
        raise argparse.ArgumentTypeError(f"must lie in [1, 120] frames per second, got {text!r}")
    return value


def cmd_render(args: argparse.Namespace) -> int:
    from robofarm import robot
    from robofarm.cli.rendering import RenderJob, render_command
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
        preset = trial_preset(args)
        params = robot.parameters(genome)
        if args.params is not None:
            params = read_params(args.params, len(params))
    still = args.out if args.out is not None else None if args.video else "robot.png"
    still_path = None if still is None else output_file(still, flag="--out", force=args.force)
    video_path = (
        None if args.video is None else output_file(args.video, flag="--video", force=args.force)
    )
    if still_path is not None and still_path == video_path:
        raise UsageError("--out, --video: give two different files")
    width, height = args.size
    job = RenderJob(
        genome=genome,
        params=tuple(params),
        preset=preset,
        view=View(width=width, height=height, camera=args.camera, fps=args.fps),
        still=still_path,
        video=video_path,
        recorded=recorded,
    )
    report = render_command(job, progress=wants_bar(args))
    if args.json:
        print_json(report)
    else:
        print(report["text"])
    return 0


def add_parsers(sub: Subparsers) -> None:
    """``render``."""
    from robofarm.worker.presets import PRESETS

    presets = sorted(PRESETS)
    draw = sub.add_parser(
        "render",
        help="a still of a robot and a video of its gait (headless; prints the trial's fitness)",
    )
    draw.add_argument("file", nargs="?", help="genome JSON file, or - for standard input")
    add_trial(draw, presets)
    draw.add_argument("--run", type=positive_int, help="a stored robot's run (with --robot)")
    draw.add_argument(
        "--robot", type=seed_number, help="the stored robot's id, with its learned params"
    )
    add_db(draw)
    draw.add_argument("--out", help="the still, PNG (default robot.png when there is no --video)")
    draw.add_argument("--video", help="the gait over the whole trial, H.264 MP4")
    draw.add_argument(
        "--fps", type=_fps, default=30.0, help="video frames per second (default %(default)g)"
    )
    draw.add_argument(
        "--size", type=_size, default=(640, 480), help="WIDTHxHEIGHT (default 640x480)"
    )
    draw.add_argument(
        "--camera",
        choices=["track", "side", "top"],
        default="track",
        help="track: follows the core; side, top: fixed, framing the whole walk "
        "(default %(default)s)",
    )
    add_force(draw)
    draw.add_argument("--json", action="store_true", help="print one JSON object, no bar")
    draw.set_defaults(func=cmd_render)
