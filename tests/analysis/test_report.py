"""``robofarm report``: the files, their determinism, and refusals with exit code 2."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from robofarm.analysis import REPORT_FILES, write_report
from robofarm.analysis.figures import series_gid
from robofarm.analysis.robots import ROBOTS_FILE
from robofarm.cli import main
from tests.analysis.conftest import LABELS, build_study
from tests.conftest import run_cli

SVG = "{http://www.w3.org/2000/svg}"


def _files(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir())}


def _lines(svg: bytes) -> dict[str, int]:
    """Points of each condition's line, by label: the SVG is well-formed, the legend
    names the conditions in their order, and each line is one path in the group of its
    condition's gid."""
    root = ET.fromstring(svg)
    texts = ["".join(t.itertext()) for t in root.iter(f"{SVG}text")]
    labels = [label for label in LABELS if label in texts]
    found = {}
    for index, label in enumerate(labels):
        group = root.find(f".//{SVG}g[@id='{series_gid(index)}']")
        assert group is not None, label
        (line,) = group.findall(f"{SVG}path")
        found[label] = sum(line.attrib["d"].count(c) for c in "ML")
    assert root.find(f".//{SVG}g[@id='{series_gid(len(labels))}']") is None  # no other line
    return found


def test_a_report_writes_every_file_and_says_where(study_url: str, tmp_path: Path) -> None:
    out = tmp_path / "report"
    written = write_report(url=study_url, out=out)
    assert sorted(p.name for p in written.files) == sorted(REPORT_FILES)
    assert (written.runs, written.conditions, written.in_progress) == (4, 2, ())
    files = _files(out)
    assert sorted(files) == sorted([*REPORT_FILES, ROBOTS_FILE])
    assert written.robots == out / ROBOTS_FILE and written.robots_note is None
    assert {"diversity_generations.svg", "diversity_paper_generations.svg"} <= set(files)
    for name in (
        "fitness_generations.svg",
        "diversity_generations.svg",
        "diversity_paper_generations.svg",
    ):
        assert _lines(files[name]) == {LABELS[0]: 3, LABELS[1]: 3}  # generations 0-2
    # Over evaluations: learning 1 at 4, 8, 12; learning 2 at 8, 16, 24, and at 12 too
    # (read off the common grid, between its generations 0 and 1).
    for name in (
        "fitness_evaluations.svg",
        "diversity_evaluations.svg",
        "diversity_paper_evaluations.svg",
    ):
        assert _lines(files[name]) == {LABELS[0]: 3, LABELS[1]: 4}
    summary = files["summary.md"].decode()
    assert f"| {LABELS[0]} | 2 (1-2) | 2 finished |" in summary
    assert f"| {LABELS[1]} | 2 (3-4) | 2 finished |" in summary
    assert "Mann-Whitney" in summary and "| generation 2 | 2 vs 2 |" in summary
    # both diversity measures, named: a column each, a comparison section each
    assert "| diversity at the end: zss | diversity at the end: paper's TED |" in summary
    assert "### Diversity (tree edit distance, zss) at the last generation" in summary
    assert "### Diversity (the paper's top-down TED) at the last generation" in summary
    assert "top-down TED (paper)" in files["diversity_paper_generations.svg"].decode()
    for name in REPORT_FILES[2:]:
        assert f"]({name})" in summary
    assert "in progress" not in summary


def test_the_same_database_gives_byte_identical_files(study_url: str, tmp_path: Path) -> None:
    write_report(url=study_url, out=tmp_path / "a")
    write_report(url=study_url, out=tmp_path / "b")
    assert _files(tmp_path / "a") == _files(tmp_path / "b")


def test_runs_in_progress_are_included_and_the_summary_says_so(
    unfinished_url: str, tmp_path: Path
) -> None:
    written = write_report(url=unfinished_url, out=tmp_path / "r")
    assert written.in_progress == (5,) and written.runs == 5
    summary = (tmp_path / "r" / "summary.md").read_text()
    assert "**Still in progress:** 5 (1 running), included with the generations" in summary
    assert "Run 6 has no completed generation yet and is left out." in summary
    assert f"| {LABELS[0]} | 3 (1-2, 5) | 2 finished, 1 running | 1–2 |" in summary
    assert "| generation 1 | 3 vs 2 |" in summary


def test_a_non_empty_directory_is_kept_unless_forced(study_url: str, tmp_path: Path) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes")
    with pytest.raises(ValueError, match=r"^--out: .*mine: not empty"):
        write_report(url=study_url, out=out)
    assert _files(out) == {"notes.txt": b"my notes"}
    write_report(url=study_url, out=out, force=True)
    assert (out / "notes.txt").read_text() == "my notes"
    assert sorted(_files(out)) == sorted([*REPORT_FILES, ROBOTS_FILE, "notes.txt"])
    write_report(url=study_url, out=out, force=True)  # and again over its own files


def test_the_command_refuses_bad_input_with_exit_2_and_one_line(
    study_url: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cases = {
        ("--runs", "1,x"): "robofarm: error: --runs: 'x': expected run ids like 1,2,5-9",
        ("--runs", "1,9"): f"robofarm: error: --runs: no run 9 in {study_url}",
        ("--runs", "3-1"): "robofarm: error: --runs: '3-1': a range must go upwards, like 1-3",
    }
    for extra, message in cases.items():
        assert main(["report", "--db", study_url, "--out", str(tmp_path / "x"), *extra]) == 2
        err = capsys.readouterr().err
        assert err == message + "\n"
    missing = tmp_path / "nope.sqlite"
    assert main(["report", "--db", f"sqlite:///{missing}", "--out", str(tmp_path / "x")]) == 2
    assert capsys.readouterr().err == (
        f"robofarm: error: --db: {missing}: no such file "
        f"(`robofarm run --db sqlite:///{missing}` creates a database)\n"
    )
    assert not (tmp_path / "x").exists()  # nothing written on bad input
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "a").touch()
    assert main(["report", "--db", study_url, "--out", str(tmp_path / "full")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_the_installed_command_writes_a_report(study_url: str, tmp_path: Path) -> None:
    done = run_cli("report", "--db", study_url, "--runs", "1-4", "--out", str(tmp_path / "r"))
    assert done.returncode == 0, done.stderr
    assert done.stdout == (
        f"wrote {tmp_path / 'r' / 'summary.md'}, generations.csv, 6 SVG figures and the "
        "paper's four panels as figure.pdf, .png and .svg: 4 runs in 2 conditions; "
        "the best robots at 0, 10 and 100 % of the search in robots.png\n"
    )


@pytest.mark.postgres
def test_postgres_gives_the_same_report_as_sqlite(
    postgres_url: str, study_url: str, tmp_path: Path
) -> None:
    build_study(postgres_url)
    write_report(url=postgres_url, out=tmp_path / "pg")
    write_report(url=study_url, out=tmp_path / "sqlite")
    pg, lite = _files(tmp_path / "pg"), _files(tmp_path / "sqlite")
    for name in REPORT_FILES[1:]:  # the runs are deterministic, so are their figures
        assert pg[name] == lite[name], name
    differ = [
        (a, b)
        for a, b in zip(
            pg["summary.md"].decode().splitlines(),
            lite["summary.md"].decode().splitlines(),
            strict=True,
        )
        if a != b
    ]
    assert len(differ) == 1 and "postgresql+psycopg://" in differ[0][0]  # the source line
