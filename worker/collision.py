"""The native height-field collision filter: same contacts as MuJoCo, found in less time.

Collision with the terrain was about three quarters of a simulation step, most of it
MuJoCo's convex solver proving that a box near the ground does not touch a terrain prism.
``csrc/hfield_box.c`` answers that question with a few separating-axis tests and hands every
box that may touch to MuJoCo's own function, so every contact, and every trajectory, is bit
for bit what stock MuJoCo computes (``tests/worker/test_collision.py``). It is an
implementation speed-up, not a physics setting: it applies to every preset, ``paper``
included, and a machine without it computes the very same numbers, only slower.

The filter is compiled on first use against the installed MuJoCo's own headers (so the
structs it reads are that version's) and cached per MuJoCo version and source. It needs a C
compiler once per machine; without one, or with ``ROBOFARM_NATIVE_COLLISION=0``, MuJoCo's
own function stays in place and a warning says so.

It calls into MuJoCo's own box-height-field code and reads that version's structs, so a
MuJoCo release can change what it computes: on 4.2.0 it is not lossless (a trajectory's
last bits differ). It is therefore active only on a MuJoCo version in ``CHECKED_MUJOCO``,
the ones ``tests/worker/test_collision.py`` has checked bit for bit against stock MuJoCo
(the locked one); on any other, MuJoCo's own function stays in place with a one-line
warning. ``ROBOFARM_NATIVE_COLLISION=force`` puts it in place all the same, for checking
it on a new version.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import warnings
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import mujoco

from robofarm.worker.stack import CHECKED_MUJOCO as CHECKED_MUJOCO  # re-exported
from robofarm.worker.stack import FILTER_SWITCH, filter_switched_off

ENV_SWITCH = FILTER_SWITCH
ENV_CACHE = "ROBOFARM_CACHE_DIR"
SOURCE_NAME = "hfield_box.c"


@dataclass(frozen=True, slots=True)
class FilterStatus:
    """Whether the filter is in MuJoCo's collision table, and if not, why not."""

    active: bool
    reason: str


class NativeFilterWarning(UserWarning):
    """The filter could not be used; simulations fall back to MuJoCo's (same results)."""


_lock = threading.Lock()
_library: ctypes.CDLL | None = None
_failure: FilterStatus | None = None
"""Why building or loading the filter failed in this process (tried, and warned, once)."""
_ACTIVE = FilterStatus(True, "active")


def _source() -> bytes:
    return (resources.files("robofarm.worker") / "csrc" / SOURCE_NAME).read_bytes()


def _mujoco_paths() -> tuple[Path, Path]:
    """The headers and the shared library of the MuJoCo this process has loaded."""
    root = Path(mujoco.__file__).parent
    libraries = sorted(root.glob("libmujoco.so*"))
    if not libraries:
        raise OSError(f"no libmujoco.so* next to {root} (only Linux wheels are supported)")
    return root / "include", libraries[-1]


def cache_dir() -> Path:
    if os.environ.get(ENV_CACHE):
        return Path(os.environ[ENV_CACHE])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "robofarm"


def library_path() -> Path:
    """Where the filter built for this MuJoCo and this source lives."""
    digest = hashlib.sha256(_source()).hexdigest()[:12]
    tag = f"{mujoco.__version__}-{digest}-{sys.platform}-{os.uname().machine}"
    return cache_dir() / f"hfield_box-{tag}.so"


def _compiler() -> str:
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name and shutil.which(name):
            return name
    raise OSError("no C compiler found (set CC, or install gcc)")


def build(target: Path) -> Path:
    """Compile the filter into ``target`` atomically: concurrent workers never load half a file."""
    include, library = _mujoco_paths()
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        source = Path(tmp) / SOURCE_NAME
        source.write_bytes(_source())
        output = Path(tmp) / target.name
        command = [
            _compiler(), "-O2", "-fPIC", "-shared", "-std=c99", f"-I{include}",
            str(source), "-o", str(output),
            f"-L{library.parent}", f"-l:{library.name}", f"-Wl,-rpath,{library.parent}", "-lm",
        ]  # fmt: skip
        done = subprocess.run(command, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            message = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
            raise OSError(f"compiling {SOURCE_NAME} failed: {message}")
        os.replace(output, target)
    return target


def _switched_off() -> FilterStatus | None:
    reason = filter_switched_off(mujoco.__version__)
    return None if reason is None else FilterStatus(False, reason)


_warned_unchecked = False


def _warn_unchecked(status: FilterStatus) -> None:
    """One line, once per process: the filter is off because this MuJoCo is unchecked."""
    global _warned_unchecked
    if _warned_unchecked or "not checked" not in status.reason:
        return
    _warned_unchecked = True
    warnings.warn(
        f"robofarm's native collision filter is off: {status.reason}; simulations use "
        "MuJoCo's own height-field collision, about 1.5x slower",
        NativeFilterWarning,
        stacklevel=3,
    )


def install() -> FilterStatus:
    """Put the filter in place for this process (idempotent); never raises."""
    global _library, _failure
    with _lock:
        if _library is not None and _library.robofarm_installed():
            return _ACTIVE
        off = _switched_off()
        if off is not None:
            _warn_unchecked(off)
            return off
        if _failure is not None:
            return _failure
        try:
            if _library is None:
                target = library_path()
                if not target.exists():
                    build(target)
                _library = ctypes.CDLL(str(target))
            _library.robofarm_install()
        except OSError as error:
            _failure = FilterStatus(False, str(error))
            warnings.warn(
                f"robofarm's native collision filter is unavailable ({error}); simulations "
                "use MuJoCo's own height-field collision: the same results, about 1.5x slower",
                NativeFilterWarning,
                stacklevel=2,
            )
            return _failure
        return _ACTIVE


def uninstall() -> None:
    """Give MuJoCo its own function back (for measuring the filter against it)."""
    with _lock:
        if _library is not None:
            _library.robofarm_uninstall()


def status() -> FilterStatus:
    with _lock:
        if _library is not None:
            if _library.robofarm_installed():
                return _ACTIVE
            return FilterStatus(False, "uninstalled in this process")
        return _switched_off() or _failure or FilterStatus(False, "not installed in this process")
