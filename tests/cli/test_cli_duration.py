"""A trial's ``--duration`` is bounded as a run's config bounds ``duration``: a typo is
refused with the rule at once, never simulated for days."""

from __future__ import annotations

from pathlib import Path

import pytest

from robofarm.cli import main
from robofarm.coordinator.config import RunConfig
from robofarm.worker.presets import MAX_TRIAL_SECONDS


def test_the_bound_is_the_run_configs() -> None:
    assert RunConfig.model_fields["duration"].metadata[-1].le == MAX_TRIAL_SECONDS == 600


@pytest.mark.parametrize("command", ["evaluate", "render", "view"])
@pytest.mark.parametrize("duration", ["1e300", "100000", "600.5"])
def test_a_duration_above_the_bound_is_exit_2_with_the_rule(
    capsys: pytest.CaptureFixture[str], command: str, duration: str
) -> None:
    with pytest.raises(SystemExit) as exited:
        main([command, "-", "--duration", duration])
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert err == (
        f"robofarm {command}: error: argument --duration: must be at most 600 simulated "
        f"seconds (as a run's duration), got '{duration}'\n"
    )


def test_the_bound_itself_is_accepted(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # Parsing passes: what fails is the file that holds no genome, not the duration.
    empty = tmp_path / "empty.json"
    empty.write_text("")
    assert main(["evaluate", str(empty), "--duration", "600"]) == 2
    assert capsys.readouterr().err.startswith(f"robofarm: error: {empty}: ")
