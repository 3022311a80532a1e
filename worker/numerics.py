"""numpy's CPU dispatch, the same on every machine: one of the contracts behind "the same
seed on the same locked stack gives the same database on any machine".

numpy chooses some of its loops by the CPU it runs on. With AVX-512 (x86-64-v4) its
float64 ``exp`` is its own, without it libm's, and the two differ in the last bit for a
few per cent of arguments. The learner's Gaussian process takes thousands of exponentials
per suggestion and L-BFGS-B amplifies a last-bit difference into another suggestion (8e-6
by the 6th sample of a 20-parameter run, then a different run): the same seed learned
differently on an AVX-512 machine than on the others. So robofarm keeps numpy to its
x86-64-v3 loops everywhere, through numpy's own switch, ``NPY_DISABLE_CPU_FEATURES``, set
before numpy is first imported (``robofarm/__init__``, inherited by every process robofarm
starts: Ray's nodes and workers, the API, containers). ``check`` refuses to learn in a
process where numpy was imported before robofarm could set it.

OpenBLAS, under numpy and SciPy, chooses its kernels by the CPU as well, and its kernels
for a newer CPU sum in another order: the same learning run differed at its second
suggestion (1e-14) on this project's AMD EPYC between a process with
``OPENBLAS_CORETYPE=Haswell`` in its environment and one without. So its kernel (Haswell's,
x86-64-v3) and the cache size its blocking is cut for are set the same way.
"""

from __future__ import annotations

import os
import platform
import sys

__all__ = ["BLAS_ENV", "DISABLED", "ENV", "NumericsError", "check", "pin", "pinned_env"]

ENV = "NPY_DISABLE_CPU_FEATURES"
DISABLED = "X86_V4 AVX512_ICL AVX512_SPR"
"""numpy's x86 feature groups above x86-64-v3 (numpy 2.4's names)."""
BLAS_ENV = {"OPENBLAS_CORETYPE": "Haswell", "OPENBLAS_L2_SIZE": "512"}
"""OpenBLAS's kernel and the L2 size (KB) it blocks for, the same on every x86 machine."""


def pinned_env() -> dict[str, str]:
    """Every variable ``pin`` sets, with its value: for processes started elsewhere (a Ray
    worker of a node robofarm did not start), which must have them before numpy loads."""
    if platform.machine() not in _X86:
        return {}
    return {ENV: os.environ.get(ENV, DISABLED)} | {
        key: os.environ.get(key, value) for key, value in BLAS_ENV.items()
    }


_X86 = ("x86_64", "AMD64")


class NumericsError(RuntimeError):
    """numpy runs loops that other machines do not: results would differ by machine."""


def pin() -> None:
    """Set numpy's switch for this process and its children, unless the user set it."""
    if platform.machine() in _X86:
        os.environ.setdefault(ENV, DISABLED)
        for key, value in BLAS_ENV.items():
            os.environ.setdefault(key, value)


def check() -> None:
    """Raise ``NumericsError`` if numpy uses its x86-64-v4 loops in this process."""
    if platform.machine() not in _X86 or "numpy" not in sys.modules:
        return
    import importlib

    features = importlib.import_module("numpy._core._multiarray_umath").__cpu_features__
    if features.get("X86_V4"):
        raise NumericsError(
            f"numpy was imported with its AVX-512 loops, whose float64 exp differs from "
            f"other machines' in the last bit and would change the learned controllers: "
            f"import robofarm before numpy, or set {ENV}='{DISABLED}' before Python starts"
        )
