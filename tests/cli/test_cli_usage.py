"""What the command line answers when a command is incomplete or asked about itself:
its usage with the choices, never argparse's internal names; the versions."""

from __future__ import annotations

import json
import subprocess
import sys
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


def test_the_groups_table_is_what_each_module_registers() -> None:
    """``robofarm COMMAND`` builds only COMMAND's group from ``GROUPS``: a command missing
    from the table, or listed under the wrong module, would parse differently alone."""
    import argparse

    from robofarm.cli.app import GROUPS, build_parser

    def commands(parser: argparse.ArgumentParser) -> list[str]:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        return list(sub.choices)

    whole = commands(build_parser())
    assert whole == [c for group in GROUPS.values() for c in group]  # --help's order
    for group in GROUPS.values():
        for command in group:
            assert commands(build_parser(command)) == list(group)


def test_a_command_loads_only_its_own_group() -> None:
    code = (
        "import sys\n"
        "from robofarm.cli import main\n"
        "try:\n"
        "    main(['runs', '--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "import json\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('robofarm.cli.'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = json.loads(out.stdout.strip().splitlines()[-1])
    assert "robofarm.cli.runs" in loaded
    assert not {"robofarm.cli.bench", "robofarm.cli.study", "robofarm.cli.render"} & set(loaded)
