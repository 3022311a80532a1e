"""``robofarm bench``: the benchmarks, each a subcommand with its own flags, printing JSON.

Each benchmark's parser takes only the flags that benchmark reads, so that a flag meant
for another one (``bench learn --budget 300``) is refused by argparse, naming the flag,
instead of being parsed and silently ignored.  ``FLAGS`` holds them by benchmark name,
next to the registry ``robofarm.bench.BENCHMARKS`` (which the bench layer keeps free of
the command line's argument types).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Mapping
from types import MappingProxyType

from robofarm.cli.common import (
    Parser,
    Subparsers,
    positive_float,
    positive_int,
    print_json,
    seed_number,
    show_usage,
)

__all__ = ["FLAGS", "add_parsers", "cmd_bench"]


def cmd_bench(args: argparse.Namespace) -> int:
    """Run the benchmark ``args.which`` names in ``robofarm.bench.BENCHMARKS``; print JSON."""
    from robofarm.bench import BENCHMARKS

    report = BENCHMARKS[args.which].run(args)
    if args.json:
        print(json.dumps(report))
    else:
        print_json(report)
    return 0


def _seed(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--seed", type=seed_number, default=0, help="the random seed (default %(default)s)"
    )


def _repeats(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--repeats",
        type=positive_int,
        default=5,
        help=f"timings of {what}, the fastest reported (default %(default)s)",
    )


def _quick(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--quick", action="store_true", help=what)


def _reference(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--genomes",
        nargs="+",
        default=[],
        metavar="GENOME",
        help="genome files to check against the paper's own code",
    )
    parser.add_argument(
        "--reference",
        default="../shared/reference",
        help="the paper reference harness (its paper-model and paper-eval; default %(default)s)",
    )


def _sim(parser: argparse.ArgumentParser) -> None:
    _repeats(parser, "each evaluation")


def _fidelity(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--robots", type=positive_int, default=100, help="random robots (default %(default)s)"
    )
    _seed(parser)
    parser.add_argument(
        "--realisations",
        type=positive_int,
        default=1,
        help="also run every preset from K start offsets and average (default %(default)s)",
    )


def _learn(parser: argparse.ArgumentParser) -> None:
    _seed(parser)
    parser.add_argument(
        "--samples",
        type=positive_int,
        nargs="+",
        metavar="N",
        help="one learning run of N samples for each N, the bench robot under `paper` "
        "(default 30 500: the paper's budget and the post-hoc phase's)",
    )


def _coordinator(parser: argparse.ArgumentParser) -> None:
    _quick(parser, "time the worker on 5 samples, scaled")
    _seed(parser)


def _farm(parser: argparse.ArgumentParser) -> None:
    _quick(parser, "a tiny run")
    _seed(parser)


def _paper(parser: argparse.ArgumentParser) -> None:
    _reference(parser)
    parser.add_argument(
        "--duration", type=positive_float, help="simulated seconds (default: the preset's, 30)"
    )
    parser.add_argument(
        "--replay",
        action="store_true",
        help="also replay the paper's own compiled model in this MuJoCo (the floor)",
    )


def _learn_reference(parser: argparse.ArgumentParser) -> None:
    from robofarm.worker.presets import PRESETS

    parser.add_argument(
        "--reference-python",
        help="the reference venv's Python, with bayes_opt 1.4.3 (default: the one "
        "/work/shared/reference/setup builds)",
    )
    parser.add_argument(
        "--robots", type=positive_int, default=20, help="robots (default %(default)s)"
    )
    parser.add_argument(
        "--first-robot",
        type=seed_number,
        default=1,
        help="the robots are `genome random`'s of this seed and the next ones "
        "(default %(default)s)",
    )
    parser.add_argument(
        "--bo-seeds",
        type=positive_int,
        default=3,
        help="learning seeds per robot on each side (at least 2; default %(default)s)",
    )
    parser.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        default="fast",
        help="the physics (default %(default)s)",
    )
    parser.add_argument(
        "--duration", type=positive_float, default=30.0, help="simulated seconds (default 30)"
    )
    parser.add_argument(
        "--budget",
        type=positive_int,
        default=30,
        help="samples per learning run (at least 2; default %(default)s)",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        help="processes, each with its own bayes_opt process (default %(default)s)",
    )


def _render(parser: argparse.ArgumentParser) -> None:
    _repeats(parser, "each still and video")
    parser.add_argument(
        "--duration",
        type=positive_float,
        default=2.0,
        help="seconds of video to time (default 2)",
    )
    _seed(parser)


def _api(parser: argparse.ArgumentParser) -> None:
    _quick(parser, "a small run and a short load")
    _seed(parser)


def _cli(parser: argparse.ArgumentParser) -> None:
    _repeats(parser, "each command")


FLAGS: Mapping[str, Callable[[argparse.ArgumentParser], None]] = MappingProxyType(
    {
        "sim": _sim,
        "fidelity": _fidelity,
        "learn": _learn,
        "diversity": _seed,
        "coordinator": _coordinator,
        "farm": _farm,
        "model": _reference,
        "paper": _paper,
        "learn-reference": _learn_reference,
        "render": _render,
        "api": _api,
        "cli": _cli,
    }
)
"""Each benchmark's own flags (besides ``--json``, which all take), by benchmark name."""


def add_parsers(sub: Subparsers) -> None:
    """``bench`` and one subcommand per benchmark of the registry, each with its flags."""
    from robofarm.bench import BENCHMARKS

    bench = sub.add_parser(
        "bench",
        help="benchmarks (print JSON)",
        description="benchmarks; each prints its report as JSON (robofarm bench BENCHMARK "
        "--help lists its flags):\n\n"
        + "\n".join(f"  {b.name:<16} {b.help}" for b in BENCHMARKS.values()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    benchmarks = bench.add_subparsers(
        title="benchmarks", metavar="BENCHMARK", dest="which", parser_class=Parser
    )
    bench.set_defaults(func=lambda _args: show_usage(bench))
    for benchmark in BENCHMARKS.values():
        # No abbreviations: learn-reference would take --reference, model's flag, as its
        # own --reference-python.
        parser = benchmarks.add_parser(
            benchmark.name, help=benchmark.help, description=benchmark.help, allow_abbrev=False
        )
        FLAGS[benchmark.name](parser)
        parser.add_argument("--json", action="store_true", help="one line of JSON")
        parser.set_defaults(func=cmd_bench)
