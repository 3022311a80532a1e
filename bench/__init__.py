"""Every benchmark of robofarm, and the one registry ``robofarm bench <name>`` reads.

One module per concern: ``sim`` (an evaluation against MuJoCo stepping alone),
``fidelity`` (a cheap preset's ranking against ``paper``'s), ``learn`` (the learner's time
against the simulation's), ``diversity`` (both tree distances, timed), ``coordinator``
(the coordinator's share of a generation), ``farm`` (CPU use at 1 and 2 workers), ``db``
(the per-generation write paths), ``model`` and ``paper`` (the ``paper`` model and its
scores against the paper's own code; ``paperreplay`` is the latter's version floor),
``learnref`` (the learner against bayes_opt; ``learnref_server`` runs in the reference's
venv), ``render`` (a still's and a video's cost), ``api`` (the REST API under the
dashboard's read load), ``cli`` (how fast a read command answers). ``common`` holds
what several share.

Adding a benchmark to the command line is one entry in ``BENCHMARKS`` and one in
``robofarm.cli.bench.FLAGS`` (the flags its subcommand takes; a test keeps the two in
step). Each entry imports its module inside its callable, never here: the command line
builds its parser from this registry, and ``robofarm --help`` must not wait for MuJoCo,
Ray or SQLAlchemy.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import argparse

__all__ = ["BENCHMARKS", "Benchmark"]


@dataclass(frozen=True, slots=True)
class Benchmark:
    """One ``robofarm bench`` subcommand: its name, its one-line help, and what it runs."""

    name: str
    help: str
    run: Callable[[argparse.Namespace], dict[str, object]]
    """Takes the parsed arguments of its own subcommand (``robofarm.cli.bench.FLAGS``
    names them), returns the JSON-able report."""


def _sim(args: argparse.Namespace) -> dict[str, object]:
    from robofarm.bench.sim import bench_sim

    return bench_sim(repeats=args.repeats)


def _fidelity(args: argparse.Namespace) -> dict[str, object]:
    from robofarm.bench.fidelity import measure

    return measure(robots=args.robots, seed=args.seed, realisations=args.realisations)


def _learn(args: argparse.Namespace) -> dict[str, object]:
    from robofarm.bench.learn import SAMPLES, bench_learn

    samples = SAMPLES if args.samples is None else tuple(args.samples)
    return bench_learn(seed=args.seed, samples=samples)


def _diversity(args: argparse.Namespace) -> dict[str, object]:
    from robofarm.bench.diversity import bench

    return bench(seed=args.seed)


def _coordinator(args: argparse.Namespace) -> dict[str, object]:
    from robofarm.bench.coordinator import bench_coordinator

    return bench_coordinator(worker_samples=5 if args.quick else None, seed=args.seed)


def _farm(args: argparse.Namespace) -> dict[str, object]:
    from robofarm.bench.farm import bench_farm

    return bench_farm(quick=args.quick, seed=args.seed)


def _model(args: argparse.Namespace) -> dict[str, object]:
    from robofarm.bench.common import reference_inputs

    reference, genomes = reference_inputs("model", args.reference, args.genomes)
    # after the checks, so that bad input is refused before MuJoCo loads
    from robofarm.bench.model import bench_reference_model

    return bench_reference_model(genomes, reference=reference)


def _paper(args: argparse.Namespace) -> dict[str, object]:
    from robofarm.bench.common import reference_inputs

    reference, genomes = reference_inputs("paper", args.reference, args.genomes)
    # after the checks, so that bad input is refused before MuJoCo loads
    from robofarm.bench.paper import compare

    return compare(genomes, reference=reference, duration=args.duration, replay=args.replay)


def _learn_reference(args: argparse.Namespace) -> dict[str, object]:
    from robofarm.bench.learnref import DEFAULT_REFERENCE_PYTHON, compare

    return compare(
        reference_python=args.reference_python or DEFAULT_REFERENCE_PYTHON,
        robots=args.robots,
        first_robot=args.first_robot,
        bo_seeds=args.bo_seeds,
        preset=args.preset,
        duration=args.duration,
        budget=args.budget,
        workers=args.workers,
    )


def _render(args: argparse.Namespace) -> dict[str, object]:
    from robofarm.bench.render import bench_render

    return bench_render(repeats=args.repeats, video_seconds=args.duration, seed=args.seed)


def _cli(args: argparse.Namespace) -> dict[str, object]:
    from robofarm.bench.cli import bench_cli

    return bench_cli(repeats=args.repeats)


def _api(args: argparse.Namespace) -> dict[str, object]:
    from robofarm.bench.api import bench_api

    return bench_api(quick=args.quick, seed=args.seed)


BENCHMARKS: Mapping[str, Benchmark] = MappingProxyType(
    {
        b.name: b
        for b in (
            Benchmark("sim", "an evaluation's cost against raw MuJoCo stepping", _sim),
            Benchmark("fidelity", "how well `fast` ranks robots the way `paper` does", _fidelity),
            Benchmark("learn", "the learner's time against the simulation's, one robot", _learn),
            Benchmark("diversity", "both tree distances (zss and the paper's), timed", _diversity),
            Benchmark(
                "coordinator", "the coordinator's share of a generation's wall time", _coordinator
            ),
            Benchmark("farm", "throughput and idle CPU of a real run at 1 and 2 workers", _farm),
            Benchmark("model", "the `paper` model against the paper's compiled one", _model),
            Benchmark("paper", "`paper` scores against the paper's own code, both grounds", _paper),
            Benchmark(
                "learn-reference",
                "the learner's gain against bayes_opt 1.4.3 as the paper runs it",
                _learn_reference,
            ),
            Benchmark("render", "seconds per still and per second of video at 640x480", _render),
            Benchmark("api", "the API's requests/s and latency under 20 dashboard clients", _api),
            Benchmark("cli", "how fast `robofarm runs` and `--help` answer from a shell", _cli),
        )
    }
)
"""Every ``robofarm bench`` subcommand by name, in the order ``--help`` lists them."""
