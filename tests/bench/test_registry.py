"""``robofarm bench``: one registry names every benchmark, and the command line reads it;
each benchmark is a subcommand that takes its own flags and refuses the others'.

The benchmarks themselves are replaced by recorders here: what is checked is which
arguments each subcommand hands on, not what the benchmark measures (the neighbouring
test files do that at toy size).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import subprocess
import sys

import pytest

from robofarm.bench import BENCHMARKS, Benchmark
from robofarm.cli import build_parser, main
from robofarm.cli.bench import FLAGS


def test_the_bench_choices_are_the_registry() -> None:
    parser = build_parser()
    for name in BENCHMARKS:
        assert parser.parse_args(["bench", name]).which == name
    with pytest.raises(SystemExit):
        parser.parse_args(["bench", "everything"])
    assert list(BENCHMARKS) == [
        "sim",
        "fidelity",
        "learn",
        "diversity",
        "coordinator",
        "farm",
        "model",
        "paper",
        "learn-reference",
        "render",
        "api",
        "cli",
    ]
    for name, benchmark in BENCHMARKS.items():
        assert benchmark.name == name and benchmark.help and "\n" not in benchmark.help


def test_the_registry_is_read_only() -> None:
    benchmark = BENCHMARKS["sim"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        benchmark.name = "other"  # type: ignore[misc]
    with pytest.raises(TypeError):
        BENCHMARKS["other"] = benchmark  # type: ignore[index]
    assert isinstance(benchmark, Benchmark)


def test_reading_the_registry_imports_no_benchmark() -> None:
    """The command line builds its parser from the registry: that must stay cheap."""
    code = (
        "import json, sys, robofarm.bench as b; b.BENCHMARKS['sim'].help; "
        "print(json.dumps(sorted(sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = json.loads(out.stdout)
    assert "robofarm.bench" in loaded
    assert not [name for name in loaded if name.startswith("robofarm.bench.")]
    heavy = ("mujoco", "ray", "sqlalchemy", "scipy", "sklearn", "skopt")
    assert not [name for name in loaded if name.split(".")[0] in heavy]


def test_the_help_lists_every_benchmark(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args(["bench", "--help"])
    text = capsys.readouterr().out
    for benchmark in BENCHMARKS.values():
        assert f"{benchmark.name} " in text and benchmark.help in text


def _recorded(
    monkeypatch: pytest.MonkeyPatch,
    module: str,
    function: str,
    argv: list[str],
    capsys: pytest.CaptureFixture[str],
) -> dict[str, object]:
    """Run ``robofarm <argv>`` with ``module.function`` replaced by a recorder: the keyword
    arguments it was called with (the report it printed is checked to be them)."""
    import importlib

    seen: dict[str, object] = {}

    def record(*args: object, **kwargs: object) -> dict[str, object]:
        seen.update(kwargs, positional=len(args))
        return {"called": function}

    monkeypatch.setattr(importlib.import_module(module), function, record)
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out) == {"called": function}
    return seen


def test_learn_reference_hands_on_its_arguments_with_the_old_defaults(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from robofarm.bench.learnref import DEFAULT_REFERENCE_PYTHON

    argv = ["bench", "learn-reference", "--json"]
    assert _recorded(monkeypatch, "robofarm.bench.learnref", "compare", argv, capsys) == {
        "positional": 0,
        "reference_python": DEFAULT_REFERENCE_PYTHON,
        "robots": 20,
        "first_robot": 1,
        "bo_seeds": 3,
        "preset": "fast",
        "duration": 30.0,
        "budget": 30,
        "workers": 1,
    }
    argv += ["--robots", "4", "--bo-seeds", "5", "--duration", "10", "--workers", "2"]
    argv += ["--preset", "paper", "--budget", "7", "--first-robot", "0"]
    argv += ["--reference-python", "/bin/true"]
    assert _recorded(monkeypatch, "robofarm.bench.learnref", "compare", argv, capsys) == {
        "positional": 0,
        "reference_python": "/bin/true",
        "robots": 4,
        "first_robot": 0,
        "bo_seeds": 5,
        "preset": "paper",
        "duration": 10.0,
        "budget": 7,
        "workers": 2,
    }


def test_fidelity_keeps_its_own_default_robot_count(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    seen = _recorded(
        monkeypatch, "robofarm.bench.fidelity", "measure", ["bench", "fidelity"], capsys
    )
    assert seen == {"positional": 0, "robots": 100, "seed": 0, "realisations": 1}
    argv = ["bench", "fidelity", "--robots", "60", "--seed", "3", "--realisations", "2"]
    seen = _recorded(monkeypatch, "robofarm.bench.fidelity", "measure", argv, capsys)
    assert seen == {"positional": 0, "robots": 60, "seed": 3, "realisations": 2}


def test_learn_reference_refuses_a_python_that_is_not_there(
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = ["bench", "learn-reference", "--reference-python", "/nonexistent/python"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("robofarm: error: reference_python:") and err.count("\n") == 1


def test_bench_cli_times_the_listing_and_names_what_it_loaded() -> None:
    """The benchmark behind the listing's speed goal: it must run the real command (a
    database with runs), and a listing that loads the learner or MuJoCo shows up in it."""
    from robofarm.bench.cli import HEAVY, bench_cli

    report = bench_cli(repeats=1, runs=3)
    listing = report["robofarm_runs"]
    assert isinstance(listing, dict) and listing["median_s"] > 0
    assert report["runs_loaded_heavy"] == []  # neither MuJoCo nor Ray, the learner, Alembic
    assert {"mujoco", "skopt", "alembic", "sqlalchemy.orm"} <= set(HEAVY)
    goal = report["goal_runs_under_s"]
    assert isinstance(goal, dict) and goal["met"] == (goal["median_s"] < goal["goal"])


def _own_flags(name: str) -> set[str]:
    """The option strings of ``robofarm bench NAME``, as its parser holds them."""
    parser = build_parser()
    (benchmarks,) = [
        action
        for action in parser._subparsers._group_actions  # type: ignore[union-attr]
        if isinstance(action, argparse._SubParsersAction)
    ]
    bench = benchmarks.choices["bench"]
    (sub,) = [a for a in bench._actions if isinstance(a, argparse._SubParsersAction)]
    return {flag for action in sub.choices[name]._actions for flag in action.option_strings}


OWN = {name: _own_flags(name) for name in BENCHMARKS}
EVERY_FLAG = set().union(*OWN.values())


def _named(flag: str, text: str) -> bool:
    """``flag`` appears as itself, not as the start of a longer one (--reference-python)."""
    return re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", text) is not None


def test_every_benchmark_has_its_flags() -> None:
    assert list(FLAGS) == list(BENCHMARKS)


@pytest.mark.parametrize("name", list(BENCHMARKS))
def test_a_benchmark_refuses_another_ones_flag_naming_it(
    name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    foreign = sorted(EVERY_FLAG - OWN[name])
    assert foreign, name
    for flag in foreign:
        with pytest.raises(SystemExit) as exited:
            main(["bench", name, flag, "1"])
        assert exited.value.code == 2
        err = capsys.readouterr().err
        assert "unrecognized arguments" in err and _named(flag, err), (flag, err)


def test_learn_refuses_learn_references_flags(capsys: pytest.CaptureFixture[str]) -> None:
    """The flags once parsed by every benchmark and silently ignored by most."""
    with pytest.raises(SystemExit) as exited:
        main(["bench", "learn", "--budget", "300", "--preset", "fast", "--duration", "5"])
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert all(_named(flag, err) for flag in ("--budget", "--preset", "--duration"))


@pytest.mark.parametrize("name", list(BENCHMARKS))
def test_a_benchmarks_help_lists_its_flags_and_no_other(
    name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exited:
        main(["bench", name, "--help"])
    assert exited.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: robofarm bench {name} ")
    assert BENCHMARKS[name].help in " ".join(text.split())
    assert all(_named(flag, text) for flag in OWN[name])
    assert not [flag for flag in EVERY_FLAG - OWN[name] if _named(flag, text)]


def test_learn_measures_30_and_500_samples_by_default(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    seen = _recorded(monkeypatch, "robofarm.bench.learn", "bench_learn", ["bench", "learn"], capsys)
    assert seen == {"positional": 0, "seed": 0, "samples": (30, 500)}
    argv = ["bench", "learn", "--samples", "3", "--seed", "2"]
    seen = _recorded(monkeypatch, "robofarm.bench.learn", "bench_learn", argv, capsys)
    assert seen == {"positional": 0, "seed": 2, "samples": (3,)}
