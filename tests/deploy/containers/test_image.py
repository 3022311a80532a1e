"""robofarm's image, as scripts/images builds it: one physics with a venv made from the lock,
the native filter shipped compiled, no compiler in it, and lean.
"""

from __future__ import annotations

import json

import pytest

from robofarm.worker.stack import current
from tests.deploy.containers.farm import Images, docker

pytestmark = [pytest.mark.container, pytest.mark.slow]

SIZE_GOAL = 1_000_000_000
STACK = (
    "import json; from robofarm.worker.stack import current; print(json.dumps(current().as_dict()))"
)


def _run(images: Images, *argv: str) -> str:
    return docker("run", "--rm", images.image, *argv, timeout=300)


def test_the_image_simulates_the_physics_of_a_venv_made_from_the_lock(images: Images) -> None:
    inside = json.loads(_run(images, "python", "-c", STACK).strip().splitlines()[-1])
    here = current().as_dict()
    assert inside["fingerprint"] == here["fingerprint"], (inside, here)
    assert inside["packages"] == here["packages"]
    # The image's filter is the one compiled at build time, active without a compiler.
    assert inside["native_filter"] is True


def test_the_image_has_no_compiler_and_no_c_headers(images: Images) -> None:
    found = _run(
        images, "sh", "-c",
        "for t in gcc cc c99 ld; do command -v $t; done; ls /usr/include; true",
    )  # fmt: skip
    assert found.split() == [], found


def test_the_image_is_lean(images: Images) -> None:
    print(images.summary())
    assert images.size <= SIZE_GOAL, images.summary()


@pytest.mark.parametrize("gl", ["egl", "osmesa"])
def test_the_image_draws_a_robot_headless(images: Images, gl: str) -> None:
    code = (
        "import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco/>'); "
        "print(mujoco.Renderer(m, 32, 32).render().shape)"
    )
    out = docker("run", "--rm", "-e", f"MUJOCO_GL={gl}", images.image, "python", "-c", code)
    assert out.strip().splitlines()[-1] == "(32, 32, 3)"
