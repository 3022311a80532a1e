"""Hostile command-line input: each case ends with exit 2 and one line naming the file or
flag and the rule, never a traceback; a hingeless robot evaluates."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest

from robofarm.cli import main


def _chain(depth: int) -> dict[str, object]:
    node: dict[str, object] = {"module": "brick", "rotation": 0}
    top = node
    for _ in range(depth):
        child: dict[str, object] = {"module": "brick", "rotation": 0}
        node["front"] = child
        node = child
    return top


def _one_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    try:
        code = main(argv)
    except SystemExit as exit_:  # argparse refuses a flag this way
        code = int(exit_.code or 0)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_a_genome_nested_past_the_recursion_limit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "deep.json"
    genome = {"format": "robofarm.genome/1", "core": {"front": _chain(600)}}
    path.write_text(json.dumps(genome))
    line = _one_line(capsys, ["mjcf", str(path)])
    assert line.startswith(f"robofarm: error: {path}: genome: nested too deep")
    path.write_text("[" * 100_000 + "]" * 100_000)
    assert "nested too deep" in _one_line(capsys, ["evaluate", str(path)])


def test_an_integer_of_4300_digits(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "big.json"
    path.write_text('{"format": "robofarm.genome/1", "core": {"front": ' + "1" * 4400 + "}}")
    line = _one_line(capsys, ["genome", "mutate", str(path), "--seed", "1"])
    assert f"{path}: genome: holds an integer of more than 4,300 digits" in line
    line = _one_line(capsys, ["genome", "random", "--seed", "9" * 5000])
    assert "argument --seed: must be a whole number >= 0" in line and len(line) < 200
    valid = tmp_path / "valid.json"
    valid.write_text(json.dumps({"format": "robofarm.genome/1", "core": {}}))
    assert "--params: must be a JSON list" in _one_line(
        capsys, ["evaluate", str(valid), "--params", "[" + "1" * 5000 + "]"]
    )


@pytest.mark.parametrize("value", ["inf", "-inf", "nan", "1e400"])
def test_a_duration_that_never_ends(
    value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line = _one_line(capsys, ["evaluate", "-", f"--duration={value}"])
    assert "argument --duration: must be a finite number > 0" in line


def test_a_corrupted_sqlite_file_is_one_line_naming_the_url(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "broken.sqlite"
    path.write_bytes(b"this is not a database" + bytes(range(256)) * 16)
    with pytest.raises(sqlite3.DatabaseError):
        sqlite3.connect(path).execute("select * from sqlite_master").fetchall()
    url = f"sqlite:///{path}"
    line = _one_line(capsys, ["runs", "--db", url])
    assert line == f"robofarm: error: database {url}: file is not a database"


@pytest.mark.parametrize(
    "value",
    ["[" * 100_000 + "]" * 100_000, '{"a": ' * 40 + "1" + "}" * 40, "1" * 5000],
)
def test_deeply_nested_or_endless_set_values(
    value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url = f"sqlite:///{tmp_path / 'r.sqlite'}"
    line = _one_line(capsys, ["run", "--set", f"mutation={value}", "--db", url])
    assert line.startswith("robofarm: error: --set mutation: ")
    assert not (tmp_path / "r.sqlite").exists()


def test_a_config_file_nested_too_deep(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "config.json"
    path.write_text('{"mutation": ' + "[" * 100_000 + "]" * 100_000 + "}")
    url = f"sqlite:///{tmp_path / 'r.sqlite'}"
    line = _one_line(capsys, ["run", "--config", str(path), "--db", url])
    assert f"{path}: nested too deep" in line


def test_a_hingeless_robot_evaluates_its_passive_body(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "hingeless.json"
    genome = {"format": "robofarm.genome/1", "core": {"front": _chain(2), "sides": _chain(0)}}
    path.write_text(json.dumps(genome))
    argv = ["evaluate", str(path), "--preset", "fast", "--duration", "1", "--learn", "5"]
    assert main([*argv, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["hinges"] == 0 and report["parameters"] == 0
    assert report["fitness"] == 0.0 and report["samples"] == 1  # the run's rule: fitness 0
    assert "nothing to learn (--learn 5 ignored)" in report["text"]
