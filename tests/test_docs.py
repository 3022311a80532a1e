"""The README's two commands are the ones CI and users run."""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(r"```sh\n(.+?)\n```", text)[:2]


def test_readme_opens_with_the_main_job_then_the_tests() -> None:
    main, tests = _readme_commands()
    assert "robofarm run" in main and "pip install" in main
    assert tests == "tests/run"


def test_the_test_command_sets_up_what_the_tests_need_then_checks_everything() -> None:
    """On a fresh machine the README's test command alone must suffice."""
    script = ROOT / "tests" / "run"
    assert os.access(script, os.X_OK)
    subprocess.run(["bash", "-n", str(script)], check=True)  # it parses
    steps = [
        line.strip()
        for line in script.read_text(encoding="utf-8").splitlines()
        if line.strip() and not line.lstrip().startswith("#")
    ]
    text = "\n".join(steps)
    for needed in (
        "pg_ctlcluster",
        "apt_install chromium",
        "apt_install docker-compose",
        "pip install -q -c requirements.lock -e '.[dev]'",
    ):
        assert needed in text, needed
    # The checks come last, in this order, after every set-up step.
    assert steps[-5:] == [
        ".venv/bin/ruff check .",
        ".venv/bin/ruff format --check .",
        ".venv/bin/mypy",
        ".venv/bin/lint-imports --no-cache  # the layers of docs/architecture.md",
        '.venv/bin/pytest "$@"',
    ]


def test_ci_runs_the_readme_test_command_verbatim() -> None:
    _, tests = _readme_commands()
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert tests in ci


def _documented_robofarm_commands() -> list[tuple[str, str]]:
    """Every ``robofarm ...`` command in the shell blocks of the README and docs/."""
    found = []
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = path.read_text(encoding="utf-8")
        blocks = re.findall(r"```sh\n(.+?)\n```", text, flags=re.S)
        for session in re.findall(r"```console\n(.+?)\n```", text, flags=re.S):
            # a session's commands: its `$ ` lines and their `> ` continuations
            commands = re.findall(r"^\$ (.*(?:\n> .*)*)", session, flags=re.M)
            blocks += [re.sub(r"\n> ", "\n", command) for command in commands]
        for block in blocks:
            joined = block.replace("\\\n", " ")
            for line in joined.splitlines():
                code = line.split(" #", 1)[0]
                for part in re.split(r"&&|(?<![>&])&(?![&>])|\|\|?|;|\$\(|\)", code):
                    words = part.split()
                    while words and re.match(r"^[A-Z_]+=", words[0]):
                        words.pop(0)  # VAR=value prefixes
                    if words and words[0].endswith("robofarm") and len(words) > 1:
                        found.append((path.name, " ".join(words[1:])))
    return found


def test_every_documented_command_is_one_the_cli_accepts() -> None:
    import shlex

    from robofarm.cli import build_parser

    commands = _documented_robofarm_commands()
    assert len(commands) >= 20
    parser = build_parser()
    for where, command in commands:
        command = re.sub(r"\s\d?[<>]&?\s*\S+", "", command)  # drop redirections
        command = re.sub(r"\$\{\w+:-([^}]*)\}", r"\1", command)  # ${PORT:-8000}: the default
        command = re.sub(r"\$\w+", "1", command)  # a shell loop's $variable: any value
        args = shlex.split(command)
        try:
            parser.parse_args(args)
        except SystemExit as error:
            if error.code == 0:  # --version and --help answer and exit 0
                continue
            raise AssertionError(f"{where}: `robofarm {command}` is refused") from error


def test_the_architecture_doc_lists_the_layers_the_import_contract_enforces() -> None:
    """docs/architecture.md's layer list is pyproject.toml's layers contract, in order, so
    the picture a newcomer reads is the rule `lint-imports` checks."""
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    contracts = config["tool"]["importlinter"]["contracts"]
    enforced = next(c["layers"] for c in contracts if c["type"] == "layers")
    doc = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    block = doc.split("<!-- layers:", 1)[1].split("<!-- /layers -->", 1)[0]
    drawn = re.findall(r"^\d+\. `([^`]+)`", block, flags=re.M)
    assert drawn == enforced
    # Every component folder is in a layer: a new one must be placed in the picture.
    folders = {p.name for p in (ROOT / "robofarm").iterdir() if p.is_symlink()} | {"cli"}
    layered = {name.removeprefix("robofarm.") for layer in enforced for name in layer.split(" | ")}
    assert layered == folders


INSTALL = re.compile(r"pip install (?:-q )?-c requirements\.lock -e '\.\[[a-z]+(?:,[a-z]+)*\]'")
"""The one spelling of an extra's install: from the checkout, at the lock's versions."""


def test_every_install_hint_spells_the_install_one_way() -> None:
    """A hint in an error message is copied into a shell as it stands: with three spellings
    one of them is wrong (robofarm is not on PyPI, so ``pip install robofarm[render]`` finds
    someone else's package or nothing, and unquoted brackets are a glob in zsh)."""
    hints = []
    for folder in ("api", "analysis", "worker", "coordinator", "robofarm/cli", "experiments"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            text = path.read_text(encoding="utf-8")
            hints += [(path, m) for m in re.findall(r"pip install[^\n\"`]*\n?[^\n\"`]*", text)]
    for page in ("README.md", "docs/tutorial.md", "docs/schema.md", "docs/guide.md"):
        text = (ROOT / page).read_text(encoding="utf-8")
        hints += [(ROOT / page, m) for m in re.findall(r"pip install[^\n`]*", text)]
    extras = [(path, hint) for path, hint in hints if "[" in hint]  # an extra named
    assert len(extras) >= 5
    for path, hint in extras:
        assert INSTALL.search(" ".join(hint.replace('"', "").split())), (path, hint)
