"""The image renders too: EGL with Mesa's software driver, MUJOCO_GL=egl, the render extra,
and a build step that fails the build if MuJoCo's renderer cannot draw there."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent


def test_the_image_installs_egl_and_the_render_extra() -> None:
    dockerfile = (ROOT / "Dockerfile").read_text()
    for package in ("libegl1", "libgl1", "libgles2", "libegl-mesa0", "libgl1-mesa-dri"):
        assert f" {package}" in dockerfile, package
    assert "MUJOCO_GL=egl" in dockerfile
    assert 'pip install ".[render]"' in dockerfile
    assert "mujoco.Renderer(" in dockerfile  # the build checks that it draws
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    render = extras["optional-dependencies"]["render"]
    assert any(r.startswith("imageio") for r in render)
    assert any(r.startswith("imageio-ffmpeg") for r in render)
    assert "robofarm[render]" in extras["optional-dependencies"]["dev"]
