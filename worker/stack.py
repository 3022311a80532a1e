"""The software that simulates a robot, and the fingerprint of the part that sets its numbers.

A 30-s walk is chaotic: another MuJoCo release, another numpy or scikit-learn, changes the
last bits of a trial and the gait that grows out of them (MuJoCo 4.2.0 against 4.0.1 turns
the README's quick run from 0.7537 m into 0.2439 m). So "same seed, same database" holds
only for the same stack, and a run records the one it is simulated with: every run stores
its ``Stack`` when it is created, every robot the fingerprint of the node that evaluated it,
and a farm sends a run's tasks only to nodes whose fingerprint is the run's
(``coordinator.physics``).

The fingerprint hashes what can change a trial's numbers: robofarm's release, Python's
minor version, the packages in ``PHYSICS_PACKAGES`` and the platform. It leaves out, on
purpose:

* the source revision (recorded, not hashed): every commit would be other physics,
  a docs fix included, and a farm updated one node at a time would stall; a code change
  that does change the numbers fails the golden test (``tests/worker/test_golden.py``);
* Python's patch release (recorded): CPython's float arithmetic is IEEE's in every 3.x.y,
  and the Debian-based image and a venv then agree;
* whether the native collision filter is active (recorded): it is switched on only for a
  MuJoCo version on which it is checked bit for bit equal to MuJoCo's own collision
  (``worker.collision.CHECKED_MUJOCO``), so a node without a compiler computes the same
  numbers.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import subprocess
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

PHYSICS_PACKAGES = ("mujoco", "numpy", "scipy", "scikit-learn", "scikit-optimize")
"""The packages whose versions can change a trial's numbers: the simulator, the arrays and
linear algebra its inputs and the learner go through, and the learner itself."""

RESOURCE_PREFIX = "robofarm-physics-"
"""A node advertises ``robofarm-physics-<fingerprint>`` as a Ray custom resource; a run's
tasks ask for a sliver of it, so Ray's own scheduler places them only on such nodes."""

LABEL_PREFIX = "robofarm-"
"""A node's readable parts, as Ray node labels (``robofarm-mujoco=4.0.1``), so that a
coordinator can say what a farm's nodes have when none matches a run."""

UNKNOWN = "unknown"
"""What a run or robot recorded before robofarm stored stacks shows in place of one."""


class OtherPhysicsError(RuntimeError):
    """A task reached a node whose fingerprint is not its run's; nothing of it is recorded."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Stack:
    """Versions that simulate: robofarm's (and its git revision), Python's, the physics
    packages', the native filter's state, the platform. Immutable; ``as_dict`` is what the
    database stores and the API shows."""

    robofarm: str
    revision: str | None
    python: str
    packages: tuple[tuple[str, str], ...]
    native_filter: bool
    platform: str

    def __post_init__(self) -> None:
        names = tuple(name for name, _ in self.packages)
        if names != PHYSICS_PACKAGES:
            raise ValueError(f"packages: expected {PHYSICS_PACKAGES} in order, got {names}")
        if not self.python.count(".") >= 1:
            raise ValueError(f"python: expected a version like 3.11.7, got {self.python!r}")

    def physics_parts(self) -> dict[str, str]:
        """The parts the fingerprint hashes, by name (see the module's docstring)."""
        major_minor = ".".join(self.python.split(".")[:2])
        return {
            "robofarm": self.robofarm,
            "python": major_minor,
            **dict(self.packages),
            "platform": self.platform,
        }

    @property
    def fingerprint(self) -> str:
        encoded = json.dumps(self.physics_parts(), sort_keys=True).encode()
        return hashlib.sha256(encoded).hexdigest()[:16]

    def as_dict(self) -> dict[str, Any]:
        return {
            "fingerprint": self.fingerprint,
            "robofarm": self.robofarm,
            "revision": self.revision,
            "python": self.python,
            "packages": dict(self.packages),
            "native_filter": self.native_filter,
            "platform": self.platform,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Stack:
        """The stack ``as_dict`` wrote; ValueError naming the field that does not read."""
        try:
            packages = data["packages"]
            stack = cls(
                robofarm=str(data["robofarm"]),
                revision=None if data.get("revision") is None else str(data["revision"]),
                python=str(data["python"]),
                packages=tuple((name, str(packages[name])) for name in PHYSICS_PACKAGES),
                native_filter=bool(data["native_filter"]),
                platform=str(data["platform"]),
            )
        except (KeyError, TypeError) as error:
            raise ValueError(f"stack: missing or malformed field {error}") from None
        if "fingerprint" in data and data["fingerprint"] != stack.fingerprint:
            raise ValueError(
                f"stack: fingerprint {data['fingerprint']} does not match its parts "
                f"({stack.fingerprint})"
            )
        return stack

    def labels(self) -> dict[str, str]:
        """Ray node labels: the fingerprint and every hashed part (``robofarm-mujoco``)."""
        return {
            f"{LABEL_PREFIX}physics": self.fingerprint,
            **{f"{LABEL_PREFIX}{name}": value for name, value in self.physics_parts().items()},
        }


def parts_of_labels(labels: Mapping[str, str]) -> dict[str, str]:
    """The hashed parts a node advertised in its labels (``Stack.labels``)."""
    return {
        key[len(LABEL_PREFIX) :]: value
        for key, value in labels.items()
        if key.startswith(LABEL_PREFIX) and key != f"{LABEL_PREFIX}physics"
    }


def differences(wanted: Mapping[str, str], found: Mapping[str, str]) -> list[str]:
    """``name wanted -> found`` for each hashed part that differs, in a stable order."""
    names = [*wanted, *(name for name in found if name not in wanted)]
    return [
        f"{name} {wanted.get(name, '(none)')} -> {found.get(name, '(none)')}"
        for name in names
        if wanted.get(name) != found.get(name)
    ]


def differences_of(wanted: Stack, found: Stack) -> list[str]:
    return differences(wanted.physics_parts(), found.physics_parts())


def resource_name(fingerprint: str) -> str:
    return f"{RESOURCE_PREFIX}{fingerprint}"


def _revision() -> str | None:
    """The git commit robofarm runs from, ``+dirty`` with uncommitted changes; None where
    it is not a git checkout (an installed wheel, the container image)."""
    source = Path(__file__).resolve().parent.parent
    if not (source / ".git").exists():
        return None
    try:
        head = subprocess.run(
            ["git", "-C", str(source), "rev-parse", "HEAD"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(source), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{head}+dirty" if dirty else head


def _version(name: str) -> str:
    from importlib import metadata  # only here: its import is a fifth of `robofarm runs`

    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "(not installed)"


@functools.cache
def _fixed_parts() -> tuple[str, str | None, str, tuple[tuple[str, str], ...], str]:
    return (
        _version("robofarm"),
        _revision(),
        platform.python_version(),
        tuple((name, _version(name)) for name in PHYSICS_PACKAGES),
        f"{sys.platform}-{platform.machine()}",
    )


CHECKED_MUJOCO = frozenset({"4.0.1"})
"""MuJoCo versions on which the native collision filter is checked bit for bit lossless
(the locked one): elsewhere ``worker.collision`` leaves it off."""
FILTER_SWITCH = "ROBOFARM_NATIVE_COLLISION"


def filter_switched_off(mujoco_version: str) -> str | None:
    """Why the native filter stays off under ``mujoco_version`` whatever the machine can
    build (``FILTER_SWITCH`` = 0, or an unchecked MuJoCo without ``force``); None: it goes
    on where it compiles. One rule for ``worker.collision`` and for a stack recorded
    without loading MuJoCo."""
    switch = os.environ.get(FILTER_SWITCH, "1")
    if switch == "0":
        return f"switched off by {FILTER_SWITCH}=0"
    if switch != "force" and mujoco_version not in CHECKED_MUJOCO:
        checked = ", ".join(sorted(CHECKED_MUJOCO))
        return f"not checked lossless on MuJoCo {mujoco_version} (checked: {checked})"
    return None


def current(*, native_filter: bool | None = None) -> Stack:
    """This process's stack. ``native_filter`` None: put the filter in place (as the first
    simulation would) and record whether it is active."""
    if native_filter is None:
        from robofarm.worker import collision  # imports MuJoCo: only when asked

        native_filter = collision.install().active
    robofarm_version, revision, python, packages, where = _fixed_parts()
    return Stack(
        robofarm=robofarm_version,
        revision=revision,
        python=python,
        packages=packages,
        native_filter=native_filter,
        platform=where,
    )


def current_without_mujoco() -> Stack:
    """This process's stack without importing MuJoCo, for a process that only queues runs
    (``robofarm study create``, ``POST /studies``: rows, no simulator). The filter is
    recorded as it will be here: on when MuJoCo's version is a checked one and a C
    compiler is found (``worker.collision``; ``ROBOFARM_NATIVE_COLLISION`` as there)."""
    import shutil

    off = filter_switched_off(_version("mujoco"))
    compiler = any(shutil.which(cc) for cc in ("cc", "gcc", "clang"))
    return current(native_filter=off is None and compiler)


@functools.cache
def current_fingerprint() -> str:
    """This process's fingerprint (the filter's state is not part of it: no MuJoCo import)."""
    return current(native_filter=False).fingerprint


def describe(data: Mapping[str, Any] | None) -> str:
    """One line for a stored stack: ``mujoco 4.0.1, numpy 2.4.6, ... (fingerprint ...)``."""
    if not data:
        return UNKNOWN
    packages = data.get("packages") or {}
    listed = ", ".join(f"{name} {packages.get(name, '?')}" for name in PHYSICS_PACKAGES)
    return (
        f"{listed}, python {data.get('python', '?')}, {data.get('platform', '?')}, "
        f"robofarm {data.get('robofarm', '?')} (physics {data.get('fingerprint', '?')})"
    )
