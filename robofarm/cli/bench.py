"""``robofarm bench``: the benchmarks, each printing its report as JSON."""

from __future__ import annotations

import argparse
import json

from robofarm.cli.common import (
    Subparsers,
    positive_float,
    positive_int,
    print_json,
    seed_number,
    show_usage,
)


def cmd_bench(args: argparse.Namespace) -> int:
    """Run the benchmark ``args.which`` names in ``robofarm.bench.BENCHMARKS``; print JSON."""
    from robofarm.bench import BENCHMARKS

    report = BENCHMARKS[args.which].run(args)
    if args.json:
        print(json.dumps(report))
    else:
        print_json(report)
    return 0


def add_parsers(sub: Subparsers) -> None:
    """``bench``: its flags are every benchmark's, each saying which reads it."""
    from robofarm.worker.presets import PRESETS

    presets = sorted(PRESETS)
    from robofarm.bench import BENCHMARKS

    bench = sub.add_parser(
        "bench",
        help="benchmarks (print JSON)",
        description="benchmarks; each prints its report as JSON:\n\n"
        + "\n".join(f"  {b.name:<16} {b.help}" for b in BENCHMARKS.values()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    bench.add_argument(
        "which",
        nargs="?",
        choices=list(BENCHMARKS),
        metavar="BENCHMARK",
        help="the benchmark (listed above)",
    )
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
        help="model, paper: the paper reference harness (its paper-model and paper-eval; "
        "default %(default)s)",
    )
    bench.add_argument(
        "--duration",
        type=positive_float,
        help="paper, learn-reference: simulated seconds (default 30)",
    )
    bench.add_argument(
        "--replay",
        action="store_true",
        help="paper: also replay the paper's own compiled model in this MuJoCo (the floor)",
    )
    bench.add_argument("--json", action="store_true", help="one line of JSON")
    bench.add_argument(
        "--repeats",
        type=positive_int,
        default=5,
        help="sim, render, cli: timings of each, the fastest reported (default %(default)s)",
    )
    bench.add_argument(
        "--robots",
        type=positive_int,
        help="fidelity: random robots (default 100); learn-reference: robots (default 20)",
    )
    bench.add_argument("--seed", type=seed_number, default=0)
    bench.add_argument(
        "--realisations",
        type=positive_int,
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
        type=seed_number,
        default=1,
        help="learn-reference: the robots are `genome random --seed N` from N = this on "
        "(default %(default)s)",
    )
    bench.add_argument(
        "--bo-seeds",
        type=positive_int,
        default=3,
        help="learn-reference: learning seeds per robot on each side (at least 2; default 3)",
    )
    bench.add_argument(
        "--preset", choices=presets, help="learn-reference: the physics (default fast)"
    )
    bench.add_argument(
        "--budget",
        type=positive_int,
        default=30,
        help="learn-reference: samples per learning run (at least 2; default 30)",
    )
    bench.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        help="learn-reference: processes, each with its own bayes_opt process (default 1)",
    )
    bench.set_defaults(func=lambda args: cmd_bench(args) if args.which else show_usage(bench))
