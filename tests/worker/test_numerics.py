"""``worker.numerics``: numpy keeps to the loops every x86 machine has, so the learner
suggests the same on any CPU (tests/worker/test_learning_reference.py holds on this one)."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(
    platform.machine() not in ("x86_64", "AMD64"), reason="numpy's x86 feature groups"
)

_PROBE = """
import json, sys, importlib
{first}
features = importlib.import_module("numpy._core._multiarray_umath").__cpu_features__
from robofarm.worker import numerics
from robofarm.worker.learning import LearningSettings, learn
try:
    learn(lambda x: float(x[0]), [0.5], settings=LearningSettings(budget=2), seed=1)
    refused = None
except numerics.NumericsError as error:
    refused = str(error)
print(json.dumps({{"v4": bool(features.get("X86_V4")), "refused": refused}}))
"""


def _probe(first: str) -> dict[str, object]:
    env = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
    out = subprocess.run(
        [sys.executable, "-c", _PROBE.format(first=first)],
        capture_output=True, text=True, env=env, timeout=120, check=True,
    )  # fmt: skip
    result: dict[str, object] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def _cpu_has_avx512() -> bool:
    from pathlib import Path

    cpuinfo = Path("/proc/cpuinfo")
    return cpuinfo.exists() and "avx512f" in cpuinfo.read_text().split()


def test_robofarm_imported_first_keeps_numpy_off_its_avx512_loops() -> None:
    result = _probe("import robofarm")
    assert result == {"v4": False, "refused": None}


def test_learning_is_refused_where_numpy_came_first_with_its_avx512_loops() -> None:
    result = _probe("import numpy")
    if not _cpu_has_avx512():
        assert result == {"v4": False, "refused": None}  # nothing to differ on this CPU
        return
    assert result["v4"] is True
    refused = str(result["refused"])
    assert "import robofarm before numpy" in refused and "NPY_DISABLE_CPU_FEATURES" in refused
