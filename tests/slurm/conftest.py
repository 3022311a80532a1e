"""The Slurm the tests submit to: the machine's own if one answers, else one started here."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.slurm.cluster import SlurmCluster, installed


@pytest.fixture(scope="session")
def slurm(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SlurmCluster]:
    cluster = SlurmCluster(workdir=Path(tmp_path_factory.mktemp("slurm")))
    if cluster.answers():
        yield cluster
        return
    missing = installed()
    if missing is not None:
        pytest.fail(
            f"Slurm is not installed ({missing} missing): tests/run installs "
            "Debian's slurm-wlm and munge"
        )
    cluster.start()
    try:
        yield cluster
    finally:
        cluster.stop()
