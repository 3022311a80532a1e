"""The image renders too: EGL with Mesa's software driver, MUJOCO_GL=egl, the render extra,
and a build step that fails the build if MuJoCo's renderer cannot draw there.

No Docker engine runs here, so the image itself is never built in the suite. Its base,
``python:3.11-slim``, is Debian bookworm, the release of the machines the suite runs on;
so a still is rendered here with EGL and with OSMesa, the OpenGL libraries the process
then has loaded are traced to their Debian packages (``dpkg -S``), and each must be one
the Dockerfile's ``apt-get install`` line brings in, itself or as a dependency
(``apt-cache depends --recurse``). Dropping a package from that line fails this test.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
APT_DEPENDS = (
    *("apt-cache", "depends", "--recurse", "--no-recommends", "--no-suggests"),
    *("--no-conflicts", "--no-breaks", "--no-replaces", "--no-enhances"),
)
GL_LIBRARY = re.compile(r"/(lib(EGL|GL|OpenGL|OSMesa|glapi|gbm|drm)[^/]*|dri/[^/]+)\.so")
LOADED = """
import sys
from robofarm.robot import Brick, Core, Genome, Hinge, develop
from robofarm.worker.presets import FAST
from robofarm.worker.render import View, render_still
from robofarm.worker.simulation import simulator_for
sim = simulator_for(develop(Genome(core=Core(front=Hinge(front=Brick())))), FAST)
render_still(sim, out=sys.argv[1], view=View(width=32, height=32))
for line in open("/proc/self/maps"):
    path = line.split()[-1]
    if path.startswith("/") and ".so" in path:
        print(path)
"""


def _apt_packages(dockerfile: str) -> list[str]:
    """The packages of the ``apt-get install`` command of the Dockerfile's last stage, the
    image itself (the build stage's compiler is not in it)."""
    final = dockerfile.rsplit("\nFROM ", 1)[-1]
    match = re.search(r"apt-get install ([^&]+)&&", final.replace("\\\n", " "))
    assert match is not None, "no apt-get install in the Dockerfile"
    return [word for word in match.group(1).split() if not word.startswith("-")]


def _closure(packages: list[str]) -> set[str]:
    out = subprocess.run(
        [*APT_DEPENDS, *packages],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return {line.split(":")[0] for line in out.splitlines() if line and line[0] not in " <"}


def _owner(path: str) -> str:
    """The Debian package of a library file (merged /usr: try the /lib spelling too)."""
    for candidate in (path, path.replace("/usr/lib/", "/lib/", 1)):
        out = subprocess.run(["dpkg", "-S", candidate], capture_output=True, text=True)
        if out.returncode == 0:
            return out.stdout.split(":")[0]
    raise AssertionError(f"{path}: no Debian package owns it")


@pytest.mark.parametrize("backend", ["egl", "osmesa"])
def test_the_image_installs_what_each_headless_renderer_loads(tmp_path: Path, backend: str) -> None:
    if shutil.which("dpkg") is None or shutil.which("apt-cache") is None:
        pytest.skip("not a Debian machine: the image's packages cannot be traced here")
    out = subprocess.run(
        [sys.executable, "-c", LOADED, str(tmp_path / "x.png")],
        env={"PATH": "/usr/bin:/bin", "MUJOCO_GL": backend},
        capture_output=True,
        text=True,
        timeout=120,
    )
    if out.returncode != 0 and backend == "osmesa" and "OSMesa" in out.stderr:
        pytest.skip("OSMesa is not installed here (tests/run installs libosmesa6)")
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "x.png").stat().st_size > 0
    loaded = {p for p in out.stdout.split() if GL_LIBRARY.search(p) and "site-packages" not in p}
    assert loaded, "no OpenGL library was loaded: the trace is broken"
    installed = _closure(_apt_packages((ROOT / "Dockerfile").read_text()))
    missing = {path: _owner(path) for path in loaded if _owner(path) not in installed}
    assert not missing, f"the Dockerfile does not install: {missing}"


def test_the_image_installs_egl_and_the_render_extra() -> None:
    dockerfile = (ROOT / "Dockerfile").read_text()
    for package in ("libegl1", "libgl1", "libgles2", "libegl-mesa0", "libgl1-mesa-dri"):
        assert f" {package}" in dockerfile, package
    assert "MUJOCO_GL=egl" in dockerfile
    assert 'pip install -c requirements.lock ".[render]"' in dockerfile
    assert "mujoco.Renderer(" in dockerfile  # the build checks that it draws
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    render = extras["optional-dependencies"]["render"]
    assert any(r.startswith("imageio") for r in render)
    assert any(r.startswith("imageio-ffmpeg") for r in render)
    assert "robofarm[render]" in extras["optional-dependencies"]["dev"]
