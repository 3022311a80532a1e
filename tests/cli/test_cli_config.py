"""Run configs on the command line: an unknown ``--set`` key named with the valid ones,
and ``robofarm config show`` printing a preset with each key's meaning."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robofarm.cli import main
from robofarm.coordinator.config import config_keys, preset_config


def test_an_unknown_set_key_is_one_line_naming_it_and_the_valid_keys(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    db = tmp_path / "r.sqlite"
    assert main(["run", "--set", "popsize=10", "--db", f"sqlite:///{db}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("robofarm: error: popsize: no such config key")
    assert "Extra inputs" not in err
    for key in ("population_size", "generations", "mutation.sigma"):
        assert key in err
    assert not db.exists()  # refused before any database is made


def test_config_show_prints_every_key_with_its_value_and_meaning(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["config", "show", "quick"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = {line.split()[0]: line for line in lines[1:]}
    assert list(rows) == list(config_keys())
    assert rows["population_size"].split()[1] == "12"
    assert rows["mutation.sigma"].split()[1] == "0.1"
    assert "survivor selection" in rows["population_size"]


def test_config_show_json_is_the_preset_and_a_description_per_key(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["config", "show", "paper", "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["config"] == preset_config("paper").model_dump(mode="json")
    assert shown["keys"]["max_evaluations"]["value"] == 1_000_000
    assert all(entry["description"] for entry in shown["keys"].values())


def test_config_show_refuses_an_unknown_preset(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exited:
        main(["config", "show", "huge"])
    assert exited.value.code == 2
    assert "invalid choice: 'huge'" in capsys.readouterr().err
