"""requirements.lock pins every package pyproject.toml asks for, and this venv is the lock.

The lock is what makes "same seed, same database" hold across machines and days: a fresh
install without it takes whatever MuJoCo is newest, and that is other physics.
"""

from __future__ import annotations

import re
import tomllib
from importlib import metadata
from pathlib import Path

from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parent.parent
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;#]+)\s*(;.*)?$")


def _lock() -> dict[str, str]:
    pins: dict[str, str] = {}
    for line in (ROOT / "requirements.lock").read_text(encoding="utf-8").splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        match = PIN.match(line)
        assert match, f"requirements.lock: not an exact pin: {line!r}"
        pins[canonicalize_name(match.group(1))] = match.group(2)
    return pins


def _declared() -> list[Requirement]:
    """Every requirement of the runtime set and of every extra, ``robofarm[...]`` resolved."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    found = [Requirement(text) for text in project["dependencies"]]
    for extra in project["optional-dependencies"].values():
        found += [Requirement(text) for text in extra]
    return [r for r in found if canonicalize_name(r.name) != "robofarm"]


def test_every_declared_package_is_pinned_within_its_range() -> None:
    pins = _lock()
    environment = default_environment()
    for requirement in _declared():
        if requirement.marker is not None and not requirement.marker.evaluate(environment):
            continue
        name = canonicalize_name(requirement.name)
        assert name in pins, (
            f"{name}: in pyproject.toml but not in requirements.lock; run scripts/lock"
        )
        assert requirement.specifier.contains(pins[name], prereleases=True), (
            f"{name}: requirements.lock has {pins[name]}, pyproject.toml asks {requirement}; "
            "run scripts/lock"
        )


def test_the_lock_names_nothing_pyproject_does_not_need() -> None:
    """A pin whose 'via' names no package of ours is left over from an older pyproject."""
    text = (ROOT / "requirements.lock").read_text(encoding="utf-8")
    blocks = re.split(r"\n(?=[A-Za-z0-9])", text.split("\n\n", 1)[-1])
    for block in blocks:
        if "==" in block:
            assert "# via" in block, f"requirements.lock: no 'via' for {block.splitlines()[0]}"


def test_the_physics_is_pinned_exactly_in_pyproject_and_in_the_lock() -> None:
    mujoco = next(r for r in _declared() if r.name == "mujoco")
    (spec,) = mujoco.specifier
    assert spec.operator == "==", f"mujoco must be pinned exactly in pyproject.toml, got {spec}"
    assert _lock()["mujoco"] == spec.version


def test_this_environment_was_installed_from_the_lock() -> None:
    """Every locked package installed here has the locked version (tests/run installs with
    ``-c requirements.lock``; a venv made otherwise simulates other physics)."""
    differing = {}
    for name, version in _lock().items():
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue  # a package of another platform's marker
        if canonicalize_name(installed) != canonicalize_name(version):
            differing[name] = (installed, version)
    assert not differing, f"installed (this venv, the lock): {differing}; run tests/run"


def test_the_native_filter_is_checked_on_the_locked_mujoco() -> None:
    """The filter is on only for MuJoCo versions its bit-for-bit tests ran on; the locked
    one must be among them (tests/worker/test_collision.py checks it on this install)."""
    from robofarm.worker import collision

    assert _lock()["mujoco"] in collision.CHECKED_MUJOCO
    assert collision.install().active, collision.status().reason
