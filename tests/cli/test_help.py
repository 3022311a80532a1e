"""Every command's help as a terminal shows it: plain text (no reST markup), and every
option that has a default says what it is."""

from __future__ import annotations

import argparse
from collections.abc import Iterator

import pytest

from robofarm.cli import build_parser


def _parsers(
    parser: argparse.ArgumentParser, name: str = "robofarm"
) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _parsers(sub, f"{name} {sub_name}")


PARSERS = dict(_parsers(build_parser()))


def shown(default: object) -> str:
    """A default as a help text writes it: 30.0 as 30, (640, 480) as 640x480."""
    if isinstance(default, float):
        return f"{default:g}"
    if isinstance(default, tuple):
        return "x".join(str(part) for part in default)
    return str(default)


def test_the_walk_finds_the_commands_and_their_subcommands() -> None:
    assert {"robofarm run", "robofarm genome random", "robofarm config show"} <= set(PARSERS)


@pytest.mark.parametrize("name", sorted(PARSERS))
def test_help_has_no_rest_markup(name: str) -> None:
    text = PARSERS[name].format_help()
    assert "``" not in text, text


@pytest.mark.parametrize("name", sorted(PARSERS))
def test_every_option_with_a_default_states_it(name: str) -> None:
    missing = []
    parser = PARSERS[name]
    for action in parser._actions:
        default = action.default
        if not action.option_strings or default in (None, False, [], argparse.SUPPRESS):
            continue
        text = parser._get_formatter()._expand_help(action) if action.help else ""
        if "default" not in text or shown(default) not in text:
            missing.append(f"{action.option_strings[0]} (default {shown(default)}): {text!r}")
    assert not missing, "\n".join(missing)


def test_presets_differ_by_command_and_each_help_says_which() -> None:
    def preset_help(command: str) -> str:
        parser = PARSERS[command]
        (action,) = [a for a in parser._actions if "--preset" in a.option_strings]
        return parser._get_formatter()._expand_help(action)

    assert "default quick" in preset_help("robofarm run")
    assert "default paper" in preset_help("robofarm evaluate")
    assert "default paper" in preset_help("robofarm render")


def test_the_coordinator_does_not_claim_one_run_at_a_time() -> None:
    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    (choice,) = [c for c in sub._choices_actions if c.dest == "coordinator"]
    assert "one by one" not in (choice.help or "")
    assert "--concurrent-runs" in PARSERS["robofarm coordinator"].format_help()


def test_run_help_says_what_generations_counts() -> None:
    text = " ".join(PARSERS["robofarm run"].format_help().split())
    assert "generations=2 evaluates generations 0, 1 and 2" in text or (
        "generations=2: 0, 1 and 2" in text
    )
