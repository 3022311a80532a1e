"""The command line as users meet it: outputs, determinism, exit codes, one-line errors."""

from __future__ import annotations

import json

import mujoco
import pytest

from robofarm import robot
from tests.conftest import run_cli


def test_genome_random_is_the_same_in_any_process_and_valid() -> None:
    first = run_cli("genome", "random", "--seed", "5")
    second = run_cli("genome", "random", "--seed", "5")
    assert first.returncode == 0 and first.stdout == second.stdout
    genome = robot.loads(first.stdout)
    assert 15 <= robot.body_size(genome) <= 20
    assert run_cli("genome", "random", "--seed", "6").stdout != first.stdout


def test_genome_mutate_reads_a_file_and_is_deterministic(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "robot.json"
    path.write_text(run_cli("genome", "random", "--seed", "2").stdout)
    a = run_cli("genome", "mutate", str(path), "--seed", "9")
    b = run_cli("genome", "mutate", str(path), "--seed", "9")
    assert a.returncode == 0 and a.stdout == b.stdout
    assert robot.loads(a.stdout) != robot.loads(path.read_text())


def test_mjcf_loads_in_mujoco(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "robot.json"
    path.write_text(run_cli("genome", "random", "--seed", "3").stdout)
    out = run_cli("mjcf", str(path))
    assert out.returncode == 0
    model = mujoco.MjModel.from_xml_string(out.stdout)
    assert model.nu == robot.develop(robot.loads(path.read_text())).hinge_count


def test_mjcf_and_evaluate_name_the_modules_not_built(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # core.sides.right.front wants core.front.front.left's cell: it and its child are skipped.
    genome = robot.Genome(
        core=robot.Core(
            front=robot.Hinge(front=robot.Brick(left=robot.Brick())),
            sides=robot.Brick(right=robot.Hinge(front=robot.Brick(up=robot.Brick()))),
        )
    )
    path = tmp_path / "robot.json"
    path.write_text(robot.dumps(genome))
    out = run_cli("mjcf", str(path))
    assert out.returncode == 0
    assert out.stderr.strip() == (
        "robofarm mjcf: note: 2 genome modules not built: core.sides.right.front "
        "(cell taken by core.front.front.left), and 1 below them"
    )
    assert mujoco.MjModel.from_xml_string(out.stdout).nu == 3
    evaluated = run_cli("evaluate", str(path), "--preset", "fast", "--duration", "0.5", "--json")
    assert evaluated.returncode == 0, evaluated.stderr
    report = json.loads(evaluated.stdout)
    assert (report["modules"], report["hinges"], report["genome_modules"]) == (10, 3, 12)
    assert report["unbuilt"] == [
        {
            "path": "core.sides.right.front",
            "reason": "cell taken",
            "taken_by": "core.front.front.left",
        },
        {"path": "core.sides.right.front.up", "reason": "parent not built", "taken_by": None},
    ]


def test_evaluate_json_with_learning(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "robot.json"
    path.write_text(run_cli("genome", "random", "--seed", "1").stdout)
    args = ("evaluate", str(path), "--preset", "fast", "--duration", "1", "--learn", "4")
    out = run_cli(*args, "--seed", "2", "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["samples"] == 4 and len(report["sample_fitness"]) == 4
    assert report["fitness"] == max(report["sample_fitness"])
    again = json.loads(run_cli(*args, "--seed", "2", "--json").stdout)
    assert again["sample_fitness"] == report["sample_fitness"]
    text = run_cli(*args, "--seed", "2")
    assert "best so far" in text.stdout and text.stdout.strip().endswith("m")


def test_evaluate_with_given_params_equals_the_genome_carrying_them(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """``--params`` (a run's learned_params) run exactly as a genome holding those values."""
    genome = robot.loads(run_cli("genome", "random", "--seed", "4").stdout)
    (tmp_path / "robot.json").write_text(robot.dumps(genome))
    count = len(robot.parameters(genome))
    params = [round(0.1 + 0.8 * i / count, 3) for i in range(count)]
    (tmp_path / "params.json").write_text(json.dumps(params))
    file = str(tmp_path / "robot.json")
    args = ("--preset", "fast", "--duration", "1", "--json")
    given = run_cli("evaluate", file, "--params", json.dumps(params), *args)
    from_file = run_cli("evaluate", file, "--params", str(tmp_path / "params.json"), *args)
    own = run_cli("evaluate", file, *args)
    assert given.returncode == 0, given.stderr
    report = json.loads(given.stdout)
    assert report["best_params"] == params
    assert json.loads(from_file.stdout)["fitness"] == report["fitness"]
    assert json.loads(own.stdout)["fitness"] != report["fitness"]
    short = run_cli("evaluate", file, "--params", "[0.5]")
    assert short.returncode == 2
    assert short.stderr.strip() == (
        f"robofarm: error: --params: this robot takes {count} values, got 1"
    )
    high = run_cli("evaluate", file, "--params", json.dumps([2.0] * count))
    assert high.returncode == 2 and "every value must lie in [0, 1]" in high.stderr


@pytest.mark.parametrize(
    ("args", "stdin", "message"),
    [
        (("evaluate", "/no/such/file.json"), None, "/no/such/file.json: cannot read"),
        (
            ("evaluate", "-"),
            '{"format": "robofarm.genome/1", "core": {"front": 3}}',
            "<stdin>: core.front: must be an object or null",
        ),
        (("genome", "random", "--seed", "x"), None, "argument --seed: must be a whole number"),
        (("genome", "random"), None, "the following arguments are required: --seed"),
        (("evaluate", "-", "--preset", "turbo"), "{}", "argument --preset: invalid choice"),
        (("evaluate", "-", "--learn", "0"), "{}", "argument --learn: must be a whole number >= 1"),
        (
            ("run", "--set", "population_size=1", "--db", "sqlite:///:memory:"),
            None,
            "population_size: Input should be greater than or equal to 2",
        ),
        (("run", "--set", "nonsense"), None, "--set 'nonsense': expected key=value"),
        (("runs", "--db", "mysql+nothing://x"), None, "database url:"),
        (("bench", "everything"), None, "argument BENCHMARK: invalid choice"),
    ],
)
def test_bad_input_exits_2_with_one_line(
    args: tuple[str, ...], stdin: str | None, message: str
) -> None:
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-m", "robofarm", *args],
        input=stdin,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert message in lines[0]
    assert "Traceback" not in out.stderr


def test_runs_lists_created_runs(tmp_path) -> None:  # type: ignore[no-untyped-def]
    url = f"sqlite:///{tmp_path / 'r.sqlite'}"
    before = run_cli("runs", "--db", url)  # a listing never creates the database it lists
    assert before.returncode == 2 and "no such file" in before.stderr
    assert not (tmp_path / "r.sqlite").exists()
    created = run_cli("run", "--queue-only", "--seed", "4", "--name", "demo", "--db", url)
    assert created.returncode == 0, created.stderr
    listing = run_cli("runs", "--db", url).stdout
    assert "queued" in listing and "demo" in listing


def test_cancel_marks_a_run_and_refuses_twice(tmp_path) -> None:  # type: ignore[no-untyped-def]
    url = f"sqlite:///{tmp_path / 'c.sqlite'}"
    run_id = run_cli("run", "--queue-only", "--db", url).stdout.strip()
    first = run_cli("cancel", run_id, "--db", url)
    assert first.returncode == 0 and f"run {run_id} cancelled" in first.stdout
    again = run_cli("cancel", run_id, "--db", url)
    assert again.returncode == 2 and "is already cancelled" in again.stderr
    assert run_cli("cancel", "99", "--db", url).returncode == 2
    assert "cancelled" in run_cli("runs", "--db", url).stdout
    resumed = run_cli("resume", run_id, "--local", "--db", url)
    assert resumed.returncode == 2 and "is cancelled, nothing to resume" in resumed.stderr


def test_coordinator_drives_queued_runs_to_the_same_result_as_resume(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tests.conftest import TINY

    url = f"sqlite:///{tmp_path / 'd.sqlite'}"
    sets = [f"--set={k}={'null' if v is None else v}" for k, v in TINY.items()]
    ids = [
        run_cli("run", "--queue-only", "--seed", str(s), "--db", url, *sets).stdout.strip()
        for s in (1, 2)
    ]
    out = run_cli("coordinator", "--once", "--local", "--json", "--db", url)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == {"finished_runs": 2}
    assert all(f"run {i}: finished at generation 2" in out.stderr for i in ids)
    listing = run_cli("runs", "--db", url).stdout
    assert listing.count("finished") == 2
    again = run_cli("coordinator", "--once", "--local", "--json", "--db", url)
    assert json.loads(again.stdout) == {"finished_runs": 0}


def test_joining_a_cluster_without_its_token_is_one_line_not_a_traceback(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import os

    url = f"sqlite:///{tmp_path / 'a.sqlite'}"
    run_id = run_cli("run", "--queue-only", "--db", url).stdout.strip()
    env = {"HOME": str(tmp_path), "RAY_AUTH_MODE": "token"}  # no token anywhere
    clean = {k: v for k, v in os.environ.items() if not k.startswith("RAY_AUTH_TOKEN")}
    import subprocess
    import sys

    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "robofarm",
            "resume",
            run_id,
            "--ray-address",
            "127.0.0.1:6399",
            "--db",
            url,
        ],
        capture_output=True,
        text=True,
        env={**clean, **env},
        timeout=120,
    )
    assert out.returncode == 1
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "refused this process" in lines[0] and "RAY_AUTH_TOKEN" in lines[0]
    assert "queued" in run_cli("runs", "--db", url).stdout  # the run was not touched


def test_evaluate_on_the_flat_strip_and_the_rules_that_zeroed_it(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "r.json"
    path.write_text(run_cli("genome", "random", "--seed", "4").stdout)
    args = ("evaluate", str(path), "--preset", "fast", "--duration", "1", "--json")
    flat = json.loads(run_cli(*args, "--terrain", "flat").stdout)
    rough = json.loads(run_cli(*args).stdout)
    assert (flat["terrain"], rough["terrain"]) == ("flat", "rough")
    assert flat["displacement"] != rough["displacement"]
    for report in (flat, rough):
        rule = report["zeroed_by"]
        assert rule in (None, "outliers", "fall")
        assert report["fitness"] == (0.0 if rule else report["displacement"])
    v1 = run_cli("evaluate", str(path), "--preset", "fast-v1", "--terrain", "flat")
    assert v1.returncode == 2
    assert v1.stderr.strip() == "robofarm: error: --terrain: fast-v1 has only its rough corridor"
    bad = run_cli(*args, "--terrain", "ice")
    assert bad.returncode == 2 and "--terrain" in bad.stderr


def test_bench_against_the_reference_refuses_bad_input_before_simulating(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "r.json"
    path.write_text(run_cli("genome", "random", "--seed", "4").stdout)
    nowhere = run_cli("bench", "model", "--reference", str(tmp_path), "--genomes", str(path))
    assert nowhere.returncode == 2 and "has no paper-model" in nowhere.stderr
    (tmp_path / "paper-eval").write_text("")
    few = run_cli("bench", "paper", "--reference", str(tmp_path), "--genomes", str(path))
    assert few.returncode == 2 and "--genomes: paper needs at least 3" in few.stderr
