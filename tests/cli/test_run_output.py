"""What ``robofarm run`` and ``resume`` print where no one watches a terminal: a line a
generation on standard error (never a bar's carriage returns), and with ``--queue-only``
the id alone or, with ``--json``, an object."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

from tests.conftest import TINY, robofarm_command, run_cli

SETS = [f"--set={k}={'null' if v is None else v}" for k, v in TINY.items()]


def test_run_off_a_terminal_logs_one_line_per_generation(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'r.sqlite'}"
    out = subprocess.run(  # stderr is a pipe: no terminal
        [*robofarm_command(), "run", "--local", "--seed", "3", "--db", url, *SETS],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert "\r" not in out.stderr and "eval/s" not in out.stderr
    lines = [line for line in out.stderr.splitlines() if ": generation " in line]
    assert len(lines) == 3, out.stderr  # generations 0, 1 and 2 of generations=2
    for generation, line in enumerate(lines):
        assert re.fullmatch(
            rf"robofarm run: run 1: generation {generation} of 0-2, "
            rf"{4 + 4 * generation}/12 robots, best -?\d+\.\d{{3}} \(elapsed \d+:\d\d:\d\d\)",
            line,
        ), line
    assert out.stdout.startswith("run 1 finished: generation 2,")


def test_queue_only_prints_the_id_alone_or_a_json_object(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'q.sqlite'}"
    plain = run_cli("run", "--queue-only", "--db", url, *SETS)
    assert plain.returncode == 0 and plain.stdout == "1\n"  # $(robofarm run --queue-only)
    shown = run_cli("run", "--queue-only", "--json", "--db", url, *SETS)
    assert shown.returncode == 0, shown.stderr
    assert json.loads(shown.stdout) == {"run": 2, "status": "queued"}
