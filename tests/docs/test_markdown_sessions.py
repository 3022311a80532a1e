"""The runner of Markdown shell sessions: it must fail when a doc and its commands disagree,
and say where and how, or a doc that "runs as shown" would be a claim nobody checks."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tests.docs.markdown_sessions import (
    Command,
    SessionError,
    as_seen,
    failures,
    matches,
    parse,
    run_sessions,
    session_env,
)

DOC = """\
Some prose with a block that is only shown:

```sh
rm -rf /
```

```console
$ echo one
one
$ printf 'a\\nb\\n' \\
>   | wc -l
2
$ cat > note.txt <<'EOF'
> kept
> EOF
$ cat note.txt; false
kept
[1]
```
"""


def test_parse_reads_commands_continuations_outputs_and_statuses() -> None:
    commands = parse(DOC)
    assert [c.text for c in commands] == [
        "echo one",
        "printf 'a\\nb\\n' \\\n  | wc -l",
        "cat > note.txt <<'EOF'\nkept\nEOF",
        "cat note.txt; false",
    ]
    assert [c.expected for c in commands] == ["one", "2", "", "kept"]
    assert [c.status for c in commands] == [0, 0, 0, 1]
    assert commands[0].line == 8


def test_a_session_runs_in_one_shell_in_the_given_directory(tmp_path: Path) -> None:
    outcomes = run_sessions(parse(DOC), tmp_path, session_env())
    assert failures(outcomes, "doc.md") == ""
    assert (tmp_path / "note.txt").read_text() == "kept\n"


def test_a_mismatch_is_reported_with_the_command_and_a_diff(tmp_path: Path) -> None:
    doc = "```console\n$ echo 'fitness: 0.3703 m'\nfitness: -0.0051 m\n$ true\n[2]\n```\n"
    report = failures(run_sessions(parse(doc), tmp_path, session_env()), "doc.md")
    assert "doc.md:2: $ echo 'fitness: 0.3703 m'" in report
    assert "-fitness: -0.0051 m\n+fitness: 0.3703 m" in report
    assert "doc.md:4: $ true\nexit status 0, the text says 2" in report


def test_ellipsis_matches_within_a_line_or_whole_lines_and_nothing_else() -> None:
    assert matches("started 2026-...  elapsed ...", "started 2026-12-22 11:58  elapsed 0:00:45")
    assert matches("head\n...\ntail", "head\ntail")
    assert matches("head\n...\ntail", "head\none\ntwo\ntail")
    assert not matches("fitness: ... m", "fitness: 0.1\nm")  # inline: one line only
    assert not matches("0.400", "0.900")  # numbers are compared exactly
    assert matches("line   \n", "line\n\n")  # trailing blanks are invisible


def test_progress_bars_are_taken_as_a_terminal_leaves_them() -> None:
    assert as_seen("a\rbar 10%\rbar 100%\r        \rdone\n") == "done\n"
    assert as_seen("run 1:  50%\r" + " " * 11 + "\r") == ""
    assert as_seen("kept\n") == "kept\n"


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split()[2]
    except FileNotFoundError:
        return False
    return state != "Z"


def test_background_jobs_die_with_the_shell(tmp_path: Path) -> None:
    """A doc's server started with ``&`` must not outlive the test, even if the doc
    forgets to stop it."""
    commands = parse("```console\n$ sleep 300 & echo $! > pid\n```\n")
    run_sessions(commands, tmp_path, session_env())
    pid = int((tmp_path / "pid").read_text())
    deadline = time.monotonic() + 5
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(pid)


def test_a_command_that_hangs_stops_the_run(tmp_path: Path) -> None:
    with pytest.raises(SessionError, match="line 1: no end after 1 s"):
        run_sessions([Command(1, "sleep 30", "", 0)], tmp_path, session_env(), timeout=1)
