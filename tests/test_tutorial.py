"""docs/tutorial.md runs as shown: every ``$`` command of its sessions, in order, in a fresh
temporary directory, each output compared with the one the page prints.

The page claims "every command here runs as shown" and "same seed, same numbers"; this is
what keeps the claim true when the code, the lock or the page changes. The runner and the
format are tests/docs/markdown_sessions.py's.
"""

from __future__ import annotations

import re
import socket
import tomllib
from pathlib import Path

import pytest

from tests.docs.markdown_sessions import failures, parse, run_sessions, session_env

ROOT = Path(__file__).resolve().parent.parent
TUTORIAL = ROOT / "docs" / "tutorial.md"


def _free_port() -> int:
    """A port nobody listens on now, for the page's ``robofarm serve`` (not 8000: another
    service or test may have it)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def test_the_tutorial_installs_the_extras_it_uses() -> None:
    """The runner uses the test venv (the dev extras, a superset), so the page's own install
    line is checked here: it must name every extra the page's commands need."""
    text = TUTORIAL.read_text(encoding="utf-8")
    install = re.search(r"pip install -q -c requirements\.lock -e '\.\[([a-z,]+)\]'", text)
    assert install is not None
    extras = set(install[1].split(","))
    assert {"render", "analysis"} <= extras
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert extras <= set(declared["project"]["optional-dependencies"])


@pytest.mark.slow
def test_the_tutorial_runs_as_shown(tmp_path: Path) -> None:
    commands = parse(TUTORIAL.read_text(encoding="utf-8"))
    assert len(commands) >= 30
    outcomes = run_sessions(commands, tmp_path, session_env({"PORT": str(_free_port())}))
    report = failures(outcomes, "docs/tutorial.md")
    assert not report, (
        "docs/tutorial.md and its commands differ (every real output: "
        "python -m tests.docs.markdown_sessions --show docs/tutorial.md):\n\n" + report
    )
