"""``coordinator.slurm``: Slurm's time limits read as sbatch reads them, batch jobs that
Slurm would refuse (or that could never requeue in time) refused, and the script itself:
what it asks Slurm for, and that bash parses it. tests/slurm runs it on a real Slurm."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from robofarm.coordinator.slurm import (
    REQUEUE,
    BatchJob,
    SlurmError,
    expected_jobs,
    format_time_limit,
    parse_time_limit,
    sbatch_lines,
)


def _job(**changes: Any) -> BatchJob:
    settings: dict[str, Any] = {
        "study": 3,
        "database_url": "postgresql+psycopg://robofarm@db.example:5432/robofarm",
        "nodes": 2,
        "cpus_per_node": 32,
        "time_limit": 24 * 3600,
        "script": Path("/home/me/robofarm-study-3.sbatch"),
        "python": Path("/home/me/venv/bin/python"),
        "physics": ("082c65fe61dcde36",),
    }
    return BatchJob(**{**settings, **changes})


@pytest.mark.parametrize(
    ("text", "seconds"),
    [
        ("30", 1800),
        ("1:30", 90),
        ("24:00:00", 86400),
        ("2-00", 172800),
        ("1-12:30", 131400),
        ("0-00:02:05", 125),
    ],
)
def test_every_form_of_sbatch_time_is_read(text: str, seconds: int) -> None:
    assert parse_time_limit(text) == seconds


@pytest.mark.parametrize("text", ["", "0", "abc", "1:2:3:4", "UNLIMITED", "-5", "1-"])
def test_a_time_that_is_not_a_finite_limit_is_refused_naming_the_option(text: str) -> None:
    with pytest.raises(SlurmError, match="--time"):
        parse_time_limit(text)


@given(st.integers(min_value=1, max_value=365 * 86400))
def test_a_written_time_limit_reads_back_as_itself(seconds: int) -> None:
    assert parse_time_limit(format_time_limit(seconds)) == seconds


def test_the_script_asks_slurm_for_the_allocation_the_signal_and_the_requeue() -> None:
    job = _job(tasks_per_node=2, partition="long", memory="64G", extra=("--qos=week",))
    assert sbatch_lines(job.text(written_by="robofarm slurm --study 3")) == [
        "--job-name=robofarm-study-3",
        "--nodes=2",
        "--ntasks-per-node=2",
        "--cpus-per-task=16",
        "--time=1-00:00:00",
        "--signal=B:USR1@180",
        "--requeue",
        "--open-mode=append",
        "--output=/home/me/robofarm-study-3-%j.log",
        "--partition=long",
        "--mem=64G",
        "--qos=week",
    ]


def test_the_script_parses_and_names_its_steps_its_work_and_its_physics(tmp_path: Path) -> None:
    text = _job().text(written_by="robofarm slurm --study 3 --nodes 2")
    script = tmp_path / "job.sbatch"
    script.write_text(text)
    subprocess.run(["bash", "-n", str(script)], check=True)
    assert "# Written by: robofarm slurm --study 3 --nodes 2" in text
    assert "robofarm node head" in text and "robofarm node worker" in text
    assert len(re.findall(r"^ *srun ", text, flags=re.M)) == 2
    assert "robofarm slurm-drive --study 3" in text
    assert text.count("--physics 082c65fe61dcde36") == 1  # in the nodes' shared arguments
    assert f'"$status" -eq {REQUEUE}' in text and "scontrol requeue" in text
    assert "export ROBOFARM_DATABASE_URL=postgresql+psycopg://robofarm@db.example" in text


def test_the_queued_work_is_named_so() -> None:
    text = _job(study=None).text(written_by="robofarm slurm --queued")
    assert "--job-name=robofarm-queued" in sbatch_lines(text)
    assert "robofarm slurm-drive --queued" in text


@pytest.mark.parametrize(
    ("changes", "option"),
    [
        ({"nodes": 0}, "--nodes"),
        ({"cpus_per_node": 6, "tasks_per_node": 4}, "--tasks-per-node"),
        ({"warning": 10}, "--warning"),
        ({"time_limit": 300, "warning": 180}, "--time"),
        ({"memory": "lots"}, "--mem"),
        ({"partition": "a b"}, "--partition"),
        ({"extra": ("--qos=long\nrm -rf /",)}, "--sbatch-option"),
        ({"physics": ("not-a-fingerprint",)}, "physics"),
        ({"python": Path("venv/bin/python")}, "absolute"),
        ({"object_store_mb": 10}, "--object-store-mb"),
    ],
)
def test_a_job_slurm_would_refuse_is_refused_naming_the_option(
    changes: dict[str, Any], option: str
) -> None:
    with pytest.raises(SlurmError, match=option):
        _job(**changes)


def test_the_jobs_to_expect_count_each_jobs_useful_time() -> None:
    day = 24 * 3600
    # 64 CPUs busy for a day less the warning and the start: about 1,530 CPU-hours a job.
    assert expected_jobs(1000 * 3600, cpus=64, time_limit=day, warning=180) == 1
    assert expected_jobs(35_000 * 3600, cpus=64, time_limit=day, warning=180) == 23
    assert expected_jobs(0, cpus=64, time_limit=day, warning=180) == 0


@given(
    st.floats(min_value=1, max_value=1e9),
    st.integers(min_value=1, max_value=4096),
    st.integers(min_value=600, max_value=7 * 86400),
)
def test_the_expected_jobs_hold_the_work(cpu_seconds: float, cpus: int, limit: int) -> None:
    jobs = expected_jobs(cpu_seconds, cpus=cpus, time_limit=limit, warning=180)
    useful = cpus * (limit - 180 - 30)
    assert jobs * useful >= cpu_seconds > (jobs - 1) * useful
