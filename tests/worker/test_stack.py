"""The stack a run records and the fingerprint of its physics parts."""

from __future__ import annotations

from dataclasses import replace

import pytest
from hypothesis import given
from hypothesis import strategies as st

from robofarm.worker import stack
from robofarm.worker.stack import PHYSICS_PACKAGES, Stack

VERSIONS = st.from_regex(r"[0-9]{1,2}\.[0-9]{1,2}\.[0-9]{1,2}", fullmatch=True)


def _stack(**changes: object) -> Stack:
    base = Stack(
        robofarm="0.1.0",
        revision="abc",
        python="3.11.7",
        packages=tuple((name, "1.0.0") for name in PHYSICS_PACKAGES),
        native_filter=True,
        platform="linux-x86_64",
    )
    return replace(base, **changes)  # type: ignore[arg-type]


def test_this_process_records_the_locked_mujoco_and_reads_back() -> None:
    here = stack.current(native_filter=False)
    assert dict(here.packages)["mujoco"] == "4.0.1"
    assert Stack.from_dict(here.as_dict()) == here
    assert here.fingerprint == stack.current_fingerprint()


@given(versions=st.lists(VERSIONS, min_size=len(PHYSICS_PACKAGES), max_size=len(PHYSICS_PACKAGES)))
def test_the_fingerprint_follows_every_physics_package(versions: list[str]) -> None:
    packages = tuple(zip(PHYSICS_PACKAGES, versions, strict=True))
    one = _stack(packages=packages)
    assert Stack.from_dict(one.as_dict()) == one
    for i, name in enumerate(PHYSICS_PACKAGES):
        bumped = list(packages)
        bumped[i] = (name, versions[i] + ".1")
        other = _stack(packages=tuple(bumped))
        assert other.fingerprint != one.fingerprint
        assert stack.differences_of(one, other) == [f"{name} {versions[i]} -> {versions[i]}.1"]


def test_revision_patch_release_and_filter_are_recorded_not_hashed() -> None:
    one = _stack()
    assert _stack(revision="def+dirty").fingerprint == one.fingerprint
    assert _stack(python="3.11.2").fingerprint == one.fingerprint
    assert _stack(native_filter=False).fingerprint == one.fingerprint
    assert _stack(python="3.12.1").fingerprint != one.fingerprint
    assert _stack(platform="linux-aarch64").fingerprint != one.fingerprint
    assert _stack(robofarm="0.2.0").fingerprint != one.fingerprint


def test_a_stored_stack_whose_parts_do_not_match_its_fingerprint_is_refused() -> None:
    data = _stack().as_dict()
    data["packages"] = {**data["packages"], "mujoco": "4.2.0"}
    with pytest.raises(ValueError, match="does not match its parts"):
        Stack.from_dict(data)
    with pytest.raises(ValueError, match="stack: missing or malformed field 'platform'"):
        Stack.from_dict({k: v for k, v in _stack().as_dict().items() if k != "platform"})


def test_labels_carry_the_parts_a_coordinator_names() -> None:
    one = _stack()
    labels = one.labels()
    assert labels["robofarm-physics"] == one.fingerprint
    assert stack.parts_of_labels(labels) == one.physics_parts()
    assert all(len(v) <= 63 for v in labels.values())  # Ray's label value limit


def test_describe_says_unknown_for_runs_recorded_before_stacks() -> None:
    assert stack.describe(None) == "unknown"
    line = stack.describe(_stack().as_dict())
    assert line.startswith("mujoco 1.0.0, numpy 1.0.0") and _stack().fingerprint in line
