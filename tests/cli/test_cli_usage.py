"""What the command line answers when a command is incomplete or asked about itself:
its usage with the choices, never argparse's internal names; the versions."""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

import pytest

from robofarm.cli import main


def test_robofarm_alone_prints_the_usage_with_the_commands(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: robofarm")
    for command in ("run", "evaluate", "study", "coordinator", "export", "config"):
        assert f"\n    {command} " in err, command
    assert "required" not in err


@pytest.mark.parametrize(
    ("group", "subcommands"),
    [
        ("genome", ["random", "mutate"]),
        ("study", ["create", "status", "cancel", "resume"]),
        ("job", ["list", "status", "resume", "cancel"]),
        ("config", ["show"]),
    ],
)
def test_a_group_alone_prints_its_own_usage(
    capsys: pytest.CaptureFixture[str], group: str, subcommands: list[str]
) -> None:
    assert main([group]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"usage: robofarm {group} ")
    for name in subcommands:
        assert f"\n    {name} " in err
    assert "_command" not in err and "required" not in err


def test_bench_alone_lists_the_benchmarks(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: robofarm bench") and "which" not in err


def test_version_names_robofarm_and_the_locked_mujoco(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit) as exited:
        main(["--version"])
    assert exited.value.code == 0
    out = capsys.readouterr().out.strip()
    lock = (Path(__file__).resolve().parents[2] / "requirements.lock").read_text("utf-8")
    locked = next(
        line.split("==")[1].strip() for line in lock.splitlines() if line.startswith("mujoco==")
    )
    assert out.startswith(f"robofarm {metadata.version('robofarm')}, ")
    assert f"MuJoCo {locked} (locked)" in out
