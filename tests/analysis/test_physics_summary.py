"""``summary.md`` names the physics stacks that simulated the runs it summarises: each
fingerprint with its readable line and how many runs, ``unknown`` for runs without a
recorded stack, and a plain warning where a condition mixes stacks."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path
from typing import Any

from sqlalchemy import update

from robofarm import db
from robofarm.analysis import write_report
from robofarm.analysis.conditions import group_conditions
from robofarm.analysis.load import Dataset
from robofarm.analysis.report import build_report
from robofarm.analysis.summary import summary_markdown
from robofarm.worker import stack
from tests.analysis.conftest import LABELS, make_run, sessions_for


def _stacks() -> tuple[dict[str, Any], dict[str, Any]]:
    """This process's stack, and one on another MuJoCo (other physics)."""
    here = stack.current(native_filter=False)
    packages = tuple((n, "4.2.0" if n == "mujoco" else v) for n, v in here.packages)
    other = dataclasses.replace(here, packages=packages)
    assert other.fingerprint != here.fingerprint
    return here.as_dict(), other.as_dict()


def _dataset(*runs: Any) -> Dataset:
    return Dataset(source="memory", runs=tuple(runs), without_generations=())


def _physics_section(summary: str) -> str:
    start = summary.index("## Physics")
    return summary[start : summary.index("## Conditions")]


def test_one_stack_is_named_with_its_line_and_count() -> None:
    here, _ = _stacks()
    runs = [make_run(i, {"learning_budget": 1}) for i in (1, 2, 3)]
    conditions = group_conditions(runs)
    summary = summary_markdown(_dataset(*runs), conditions, stacks=dict.fromkeys((1, 2, 3), here))
    section = _physics_section(summary)
    line = stack.describe(here)
    assert "mujoco " in line and here["fingerprint"] in line
    assert f"| `{here['fingerprint']}` | {line} | 3 (1-3) |" in section
    assert "unknown |" not in section and "Mixed physics" not in summary
    assert "differs between conditions" not in summary


def test_runs_without_a_stack_are_unknown() -> None:
    here, _ = _stacks()
    runs = [make_run(i, {"learning_budget": 1}) for i in (1, 2)]
    summary = summary_markdown(_dataset(*runs), group_conditions(runs), stacks={1: here, 2: None})
    section = _physics_section(summary)
    assert f"| `{here['fingerprint']}` | {stack.describe(here)} | 1 (1) |" in section
    assert "| unknown | not recorded | 1 (2) |" in section
    # One condition whose runs are not all known to share a physics: said plainly.
    assert "**Mixed physics:**" in section
    assert f"run 1 under `{here['fingerprint']}`; run 2 with no recorded stack (unknown)" in section


def test_a_condition_mixing_fingerprints_is_warned_about() -> None:
    here, other = _stacks()
    runs = [
        make_run(1, {"learning_budget": 1}),
        make_run(2, {"learning_budget": 1}),
        make_run(3, {"learning_budget": 2}),
        make_run(4, {"learning_budget": 2}),
    ]
    stacks = {1: here, 2: here, 3: here, 4: other}
    summary = summary_markdown(_dataset(*runs), group_conditions(runs), stacks=stacks)
    section = _physics_section(summary)
    assert f"| `{here['fingerprint']}` | {stack.describe(here)} | 3 (1-3) |" in section
    assert f"| `{other['fingerprint']}` | {stack.describe(other)} | 1 (4) |" in section
    assert "mujoco 4.2.0" in stack.describe(other)
    warnings = [line for line in section.splitlines() if line.startswith("**Mixed physics:**")]
    assert len(warnings) == 1  # the first condition is all one physics
    assert "learning_budget=2" in warnings[0]
    assert (
        f"run 3 under `{here['fingerprint']}`; run 4 under `{other['fingerprint']}`"
        in (warnings[0])
    )


def test_conditions_each_of_one_physics_but_not_the_same_are_warned_about() -> None:
    here, other = _stacks()
    runs = [make_run(1, {"learning_budget": 1}), make_run(2, {"learning_budget": 2})]
    summary = summary_markdown(_dataset(*runs), group_conditions(runs), stacks={1: here, 2: other})
    assert "Mixed physics" not in summary
    assert "**Physics differs between conditions:**" in summary
    assert f"learning_budget=2 under `{other['fingerprint']}`" in summary


def test_without_stacks_read_there_is_no_physics_section() -> None:
    runs = [make_run(1, {"learning_budget": 1})]
    assert "## Physics" not in build_report(_dataset(*runs))[1]["summary.md"]


def test_the_written_report_reads_each_runs_stack(study_url: str, tmp_path: Path) -> None:
    """The real study's runs recorded no stack: 4 unknown. With stacks written into a copy
    (runs 1-3 this one, run 4 another MuJoCo), the second condition mixes."""
    write_report(url=study_url, out=tmp_path / "plain", robots=False)
    plain = _physics_section((tmp_path / "plain" / "summary.md").read_text())
    assert "| unknown | not recorded | 4 (1-4) |" in plain
    assert "Mixed physics" not in plain

    target = tmp_path / "stacked.sqlite"
    shutil.copyfile(study_url.removeprefix("sqlite:///"), target)
    url = f"sqlite:///{target}"
    here, other = _stacks()
    sessions, engine = sessions_for(url)
    try:
        with sessions() as session:
            for run_id, recorded in ((1, here), (2, here), (3, here), (4, other)):
                session.execute(
                    update(db.Run)
                    .where(db.Run.id == run_id)
                    .values(stack=recorded, fingerprint=recorded["fingerprint"])
                )
            session.commit()
    finally:
        engine.dispose()
    write_report(url=url, out=tmp_path / "stacked", robots=False)
    summary = (tmp_path / "stacked" / "summary.md").read_text()
    section = _physics_section(summary)
    assert f"| `{here['fingerprint']}` | {stack.describe(here)} | 3 (1-3) |" in section
    assert f"| `{other['fingerprint']}` | {stack.describe(other)} | 1 (4) |" in section
    assert "| unknown |" not in section
    (warning,) = [line for line in section.splitlines() if line.startswith("**Mixed physics:**")]
    assert LABELS[1] in warning and LABELS[0] not in warning
