"""What ``pip install robofarm`` puts in site-packages: the ``robofarm`` namespace and nothing else.

The repository keeps the user's layout (``db/``, ``worker/`` ... at the top) and ``robofarm/``
links to those folders, so the wheel must carry them under ``robofarm/`` only: a notebook's own
``db.py`` must never shadow, or be shadowed by, robofarm.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SUBPACKAGES = ("robot", "worker", "coordinator", "db", "api", "analysis", "experiments", "bench")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    # Built from a copy: setuptools builds in the tree, and a stale build/ would leak into it.
    source = out / "src"
    shutil.copytree(
        ROOT,
        source,
        symlinks=True,
        ignore=shutil.ignore_patterns(
            ".git",
            ".venv",
            "build",
            "*.egg-info",
            "__pycache__",
            ".*_cache",
            ".hypothesis",
            "*.sqlite*",
        ),
    )
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            "-w",
            str(out),
            str(source),
        ],
        check=True,
        capture_output=True,
    )
    (found,) = out.glob("robofarm-*.whl")
    return found


def test_the_wheel_holds_only_the_robofarm_namespace(wheel: Path) -> None:
    names = zipfile.ZipFile(wheel).namelist()
    tops = {name.split("/", 1)[0] for name in names}
    assert {top for top in tops if not top.endswith(".dist-info")} == {"robofarm"}
    for package in SUBPACKAGES:
        assert f"robofarm/{package}/__init__.py" in names
    # The data the packages read at run time travels with them.
    assert any(name.startswith("robofarm/worker/csrc/") for name in names)
    assert "robofarm/api/static/dashboard.html" in names
    assert any(name.startswith("robofarm/db/migrations/versions/r0001") for name in names)


def test_a_fresh_venv_imports_robofarm_db_and_not_db(wheel: Path, tmp_path: Path) -> None:
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            str(python),
            "install",
            "-q",
            "--no-deps",
            str(wheel),
        ],
        check=True,
        capture_output=True,
    )
    # Dependencies come from this interpreter's site-packages, read as a plain path: its .pth
    # files (the editable install's finder among them) are not run, so robofarm is the wheel's.
    site = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    Path(site, "deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    probe = (
        "import importlib.util as u, robofarm.db, robofarm.worker.task, robofarm.api.app\n"
        "from robofarm.api.routes.page import _read\n"
        "from robofarm.worker.collision import _source\n"
        "assert 'robofarm' in _read('dashboard.html') and _source()\n"  # data read from the wheel
        "print(robofarm.db.__file__)\n"
        "print([n for n in " + repr(SUBPACKAGES) + " if u.find_spec(n) is not None])\n"
    )
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    result = subprocess.run(
        [str(python), "-c", probe],
        cwd=tmp_path,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    where, importable = result.stdout.splitlines()
    assert where.startswith(site)
    assert importable == "[]"
