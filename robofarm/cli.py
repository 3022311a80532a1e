"""``robofarm``: the one command in front of every component.

Bad input of any kind (a flag, a file, a genome) ends with exit code 2 and a single line
naming what to fix; a traceback here would mean a bug in robofarm, not in the user's input.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from typing import NoReturn

import numpy as np

import robot
from worker.presets import PRESETS, get_preset

USAGE_ERROR = 2


class UsageError(ValueError):
    """Bad input from the command line, reported as one line and exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(USAGE_ERROR)


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {value}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {value}")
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
    from worker.model import mjcf

    genome = read_genome(args.file)
    sys.stdout.write(mjcf(robot.develop(genome), get_preset(args.preset)))
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from robofarm.evaluate import evaluate_command

    genome = read_genome(args.file)
    preset = get_preset(args.preset)
    if args.duration is not None:
        preset = preset.with_duration(args.duration)
    report = evaluate_command(
        genome, preset=preset, learn=args.learn, seed=args.seed, progress=not args.json
    )
    if args.json:
        _print_json(report)
    else:
        print(report["text"])
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from robofarm import benchmarks

    runners: dict[str, Callable[[], dict[str, object]]] = {
        "sim": lambda: benchmarks.bench_sim(repeats=args.repeats),
        "fidelity": lambda: benchmarks.bench_fidelity(robots=args.robots, seed=args.seed),
        "learn": lambda: benchmarks.bench_learn(seed=args.seed),
        "diversity": lambda: benchmarks.bench_diversity(seed=args.seed),
    }
    report = runners[args.which]()
    if args.json:
        print(json.dumps(report))
    else:
        _print_json(report)
    return 0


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
    ev.add_argument("--json", action="store_true", help="print one JSON object")
    ev.set_defaults(func=cmd_evaluate)

    bench = sub.add_parser("bench", help="benchmarks (print JSON)")
    bench.add_argument("which", choices=["sim", "fidelity", "learn", "diversity"])
    bench.add_argument("--json", action="store_true", help="one line of JSON")
    bench.add_argument("--repeats", type=_positive_int, default=3)
    bench.add_argument("--robots", type=_positive_int, default=60)
    bench.add_argument("--seed", type=_seed, default=0)
    bench.set_defaults(func=cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result: int = args.func(args)
    except (UsageError, robot.GenomeError, ValueError) as error:
        sys.stderr.write(f"robofarm: error: {error}\n")
        return USAGE_ERROR
    except KeyboardInterrupt:
        sys.stderr.write("robofarm: interrupted\n")
        return 130
    except BrokenPipeError:
        return 0
    return result
