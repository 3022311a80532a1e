"""Shell sessions in Markdown, run and compared with the output they show.

A doc that says "every command here runs as shown" is only true while something runs it.
This runs the sessions of a Markdown file in order, in one bash, in a directory of the
caller's (a fresh temporary one in the tests), and reports each command whose output or exit
status differs from the text, with a diff.

The format, chosen so the page reads as a terminal does:

* A session is a fenced block whose info string is ``console``. Other blocks (``sh``,
  ``python``, plain ones) are shown, not run: use them for what cannot run here (a viewer
  window, a farm, a foreground server).
* ``$ `` starts a command; the lines after it that start with ``> `` (the shell's PS2)
  continue it, as a terminal shows a ``\\``-continued line or a here-document.
* The lines up to the next ``$ `` or the block's end are the output: standard output and
  error together, as a terminal shows them. A last line ``[N]`` is the exit status (cram's
  convention); without it the command must exit 0.
* ``...`` matches any text within its line; a line that is only ``...`` matches any number
  of whole lines (doctest's ELLIPSIS). Use it only for what truly varies (timestamps,
  elapsed times, paths): whatever is deterministic under the locked stack (fitness values,
  correlations, ids) is written out and compared exactly.

Commands share one shell, so ``cd``, variables and files carry from one to the next (a
command's id captured with ``RUN=$(... | jq .id)`` is there for the later ones), and
everything the shell started, background servers included, is killed at the end. Output is
taken as a terminal would finally show it: Python's streams unbuffered (so standard output
and error interleave as on a terminal) and a line overwritten with carriage returns (a
progress bar) reduced to what is left on it, a bar that erases itself to nothing.

``python -m tests.docs.markdown_sessions docs/tutorial.md`` runs a file in a temporary
directory and prints the differences (``--show``: every real output too), for fixing a doc
by hand.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import os
import re
import selectors
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

_FENCE = re.compile(r"^(?P<indent> {0,3})(?P<fence>`{3,}|~{3,})\s*(?P<info>[^\s`]*)")
_STATUS = re.compile(r"^\[(\d+)\]$")
ELLIPSIS = "..."


@dataclass(frozen=True, slots=True)
class Command:
    """One ``$`` command of a session and what the document says it prints."""

    line: int  # 1-based line of its ``$`` in the document
    text: str  # the command as the shell reads it (continuation lines joined by newlines)
    expected: str  # the output shown, lines joined by newlines, no trailing newline
    status: int  # the exit status shown (``[N]``), else 0


@dataclass(frozen=True, slots=True)
class Outcome:
    """What a command really printed and returned."""

    command: Command
    output: str
    status: int

    @property
    def ok(self) -> bool:
        return self.status == self.command.status and matches(self.command.expected, self.output)

    def report(self, where: str) -> str:
        """The command, where it is, and a diff of the text against the output: enough to
        fix the doc without running anything by hand."""
        head = f"{where}:{self.command.line}: $ {self.command.text.splitlines()[0]}"
        parts = [head]
        if self.status != self.command.status:
            parts.append(f"exit status {self.status}, the text says {self.command.status}")
        if not matches(self.command.expected, self.output):
            diff = difflib.unified_diff(
                self.command.expected.splitlines(),
                self.output.splitlines(),
                "the text",
                "the output",
                lineterm="",
            )
            parts.append("\n".join(diff))
        return "\n".join(parts)


class SessionError(RuntimeError):
    """The shell could not run a command to its end (timed out or died): the commands
    after it would only fail for that reason, so the run stops."""


def parse(markdown: str) -> list[Command]:
    """The commands of every ``console`` block, in document order."""
    commands: list[Command] = []
    lines = markdown.splitlines()
    index = 0
    while index < len(lines):
        opening = _FENCE.match(lines[index])
        index += 1
        if opening is None:
            continue
        fence = opening["fence"]
        body: list[tuple[int, str]] = []
        while index < len(lines) and not lines[index].lstrip().startswith(fence):
            body.append((index + 1, lines[index]))
            index += 1
        index += 1  # the closing fence
        if opening["info"] == "console":
            commands.extend(_session(body))
    return commands


def _session(body: Sequence[tuple[int, str]]) -> Iterator[Command]:
    """The commands of one block: each ``$`` line, its ``>`` continuations, its output."""
    current: tuple[int, list[str], list[str]] | None = None
    for number, line in body:
        if line.startswith("$ ") or line == "$":
            if current is not None:
                yield _command(*current)
            current = (number, [line[2:]], [])
        elif current is None:
            if line.strip():
                raise ValueError(f"line {number}: a session starts with a `$ ` command")
        elif not current[2] and (line.startswith("> ") or line == ">"):
            current[1].append(line[2:])
        else:
            current[2].append(line)
    if current is not None:
        yield _command(*current)


def _command(line: int, text: list[str], output: list[str]) -> Command:
    while output and not output[-1].strip():
        output.pop()
    status = 0
    if output and (found := _STATUS.match(output[-1].strip())):
        status = int(found[1])
        output.pop()
    return Command(line, "\n".join(text), "\n".join(output).rstrip(), status)


def _pattern(expected: str) -> re.Pattern[str]:
    parts: list[str] = []
    for line in expected.splitlines():
        if line.strip() == ELLIPSIS:
            parts.append(r"(?:[^\n]*\n)*?")
        else:
            pieces = line.rstrip().split(ELLIPSIS)
            parts.append("[^\n]*?".join(re.escape(p) for p in pieces) + r"\n")
    return re.compile("".join(parts))


def matches(expected: str, output: str) -> bool:
    """Whether ``output`` is ``expected`` with its ``...`` filled in (trailing blanks of a
    line and blank lines at the end ignored, as a reader cannot see them)."""
    lines = [line.rstrip() for line in output.splitlines()]
    while lines and not lines[-1]:
        lines.pop()
    text = "".join(f"{line}\n" for line in lines)
    return _pattern(expected).fullmatch(text) is not None


def as_seen(raw: str) -> str:
    """``raw`` as a terminal finally shows it: each carriage return sends the cursor back
    to the line's start, where the next characters overwrite; a line that held only a
    progress bar that erased itself is gone."""
    seen: list[str] = []
    for line in raw.split("\n"):
        if "\r" not in line:
            seen.append(line)
            continue
        cells: list[str] = []
        for segment_index, segment in enumerate(line.split("\r")):
            if segment_index == 0:
                cells = list(segment)
                continue
            cells[: len(segment)] = list(segment)
        shown = "".join(cells).rstrip()
        if shown:
            seen.append(shown)
    return "\n".join(seen)


class Shell:
    """One bash for a whole document, in its own process group, so that everything a
    session starts (``serve ... &``) goes when the shell does, whatever failed."""

    def __init__(self, cwd: Path, env: Mapping[str, str]) -> None:
        self._scratch = Path(tempfile.mkdtemp(prefix="sessions-"))  # outside cwd: no stray files
        self._token = f"__session_{uuid.uuid4().hex}__"
        self._process = subprocess.Popen(
            ["bash", "--noprofile", "--norc"],
            cwd=cwd,
            env=dict(env),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self._selector = selectors.DefaultSelector()
        if self._process.stdout is None or self._process.stdin is None:
            raise RuntimeError("bash started without pipes")
        self._selector.register(self._process.stdout, selectors.EVENT_READ)
        self._pending = b""

    def run(self, command: Command, timeout: float) -> Outcome:
        """Run one command to its end; its output is read from a file, so the shell's own
        pipe carries only the status line and a command cannot forge it."""
        output = self._scratch / "output"
        script = (
            f"{{ {command.text}\n}} >{output} 2>&1 </dev/null\nprintf '\\n{self._token} %d\\n' $?\n"
        )
        stdin = self._process.stdin
        if stdin is None:
            raise RuntimeError("bash has no standard input")
        try:
            stdin.write(script.encode())
            stdin.flush()
        except BrokenPipeError:
            raise SessionError(f"line {command.line}: the shell is gone") from None
        status = self._status(command, timeout)
        raw = output.read_bytes().decode("utf-8", errors="replace")
        return Outcome(command, as_seen(raw), status)

    def _status(self, command: Command, timeout: float) -> int:
        deadline = time.monotonic() + timeout
        stdout = self._process.stdout
        if stdout is None:
            raise RuntimeError("bash has no standard output")
        while True:
            for line in self._pending.split(b"\n")[:-1]:
                if line.startswith(self._token.encode()):
                    self._pending = b""
                    return int(line.split()[1])
            left = deadline - time.monotonic()
            if left <= 0:
                raise SessionError(f"line {command.line}: no end after {timeout:.0f} s")
            if self._selector.select(left):
                chunk = os.read(stdout.fileno(), 65536)
                if not chunk:
                    raise SessionError(f"line {command.line}: the shell exited")
                self._pending += chunk

    def close(self) -> None:
        """Stop the shell's process group (background servers included): SIGTERM, time
        to shut down cleanly, then SIGKILL for whatever is left."""
        group = self._process.pid
        with contextlib.suppress(ProcessLookupError):
            os.killpg(group, signal.SIGTERM)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            self._process.poll()  # reap the shell, so that the group can empty
            try:
                os.killpg(group, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(group, signal.SIGKILL)
        self._process.wait()
        self._selector.close()
        for stream in (self._process.stdin, self._process.stdout):
            if stream is not None:
                stream.close()
        for leftover in self._scratch.iterdir():
            leftover.unlink()
        self._scratch.rmdir()

    def __enter__(self) -> Shell:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()


def run_sessions(
    commands: Sequence[Command],
    cwd: Path,
    env: Mapping[str, str],
    timeout: float = 600.0,
) -> list[Outcome]:
    """Every command's outcome, in order. A mismatch does not stop the run (the fix of one
    doc shows every stale output at once); a command that hangs or kills the shell does."""
    with Shell(cwd, env) as shell:
        return [shell.run(command, timeout) for command in commands]


def failures(outcomes: Sequence[Outcome], where: str) -> str:
    """One report of every command whose output or status differs, empty when none does."""
    return "\n\n".join(outcome.report(where) for outcome in outcomes if not outcome.ok)


def session_env(extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment a reader has after the doc's install step: this interpreter's
    virtualenv first on PATH (as ``source .venv/bin/activate`` puts it), Python unbuffered
    (terminal ordering), no database or Ray address inherited from the caller."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("ROBOFARM_", "RAY_"))}
    bin_dir = str(Path(sys.executable).parent)
    env["PATH"] = os.pathsep.join([bin_dir, env.get("PATH", "")])
    env["VIRTUAL_ENV"] = str(Path(sys.executable).parent.parent)
    env["PYTHONUNBUFFERED"] = "1"
    env.pop("PYTHONPATH", None)
    env.update(extra or {})
    return env


def main(argv: Sequence[str] | None = None) -> int:
    """Run a Markdown file's sessions in a fresh temporary directory; print the differences."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("markdown", type=Path)
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds per command")
    parser.add_argument(
        "--show", action="store_true", help="also print every command's real output and status"
    )
    args = parser.parse_args(argv)
    commands = parse(args.markdown.read_text(encoding="utf-8"))
    with tempfile.TemporaryDirectory(prefix="sessions-cwd-") as cwd:
        outcomes = run_sessions(commands, Path(cwd), session_env(), args.timeout)
    if args.show:
        for outcome in outcomes:
            print(f"$ {outcome.command.text}\n{outcome.output}\n[{outcome.status}]\n")
    report = failures(outcomes, str(args.markdown))
    print(report or f"{len(commands)} commands, every output as shown")
    return 1 if report else 0


if __name__ == "__main__":
    sys.exit(main())
