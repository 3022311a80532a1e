"""``robofarm view`` on a real display: an Xvfb server, MuJoCo's viewer through GLFW, the
robot drawn and moving in its window, and Ctrl-C ending it with the trials' fitness."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from robofarm import robot
from tests.cli.test_render_cli import GENOME
from tests.conftest import robofarm_command, run_cli

pytestmark = pytest.mark.slow

SOCKETS = Path("/tmp/.X11-unix")


@pytest.fixture
def display() -> Iterator[str]:
    """A fresh Xvfb on a display number nothing else uses (tests/run installs xvfb)."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (tests/run installs xvfb)")
    number = next(n for n in range(90, 200) if not (SOCKETS / f"X{n}").exists())
    server = subprocess.Popen(
        ["Xvfb", f":{number}", "-screen", "0", "1920x1080x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 20
        while not (SOCKETS / f"X{number}").exists():
            assert server.poll() is None and time.monotonic() < deadline, "Xvfb did not start"
            time.sleep(0.1)
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=10)


def _screen(display: str) -> np.ndarray:
    from PIL import ImageGrab

    return np.asarray(ImageGrab.grab(xdisplay=display)).astype(int)


def _core_pixels(picture: np.ndarray) -> int:
    """The core module's yellow, which nothing else in the scene or the viewer's UI has."""
    return int(((picture[..., 0] > 150) & (picture[..., 1] > 120) & (picture[..., 2] < 90)).sum())


def test_view_shows_the_robot_moving_and_ctrl_c_reports_its_trials(
    tmp_path: Path, display: str
) -> None:
    genome = tmp_path / "robot.json"
    genome.write_text(robot.dumps(GENOME))
    env = {**os.environ, "DISPLAY": display, "MUJOCO_GL": "glfw"}
    viewer = subprocess.Popen(
        [*robofarm_command(), "view", str(genome), "--preset", "fast", "--duration", "1"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 90
        while _core_pixels(_screen(display)) < 20:
            assert viewer.poll() is None, viewer.communicate()[1]
            assert time.monotonic() < deadline, "the robot never appeared in the window"
            time.sleep(0.5)
        first = _screen(display)
        time.sleep(0.5)
        later = _screen(display)
        moved = np.any(np.abs(first - later) > 30, axis=2).sum()
        assert moved > 200, "the window shows a still picture, not the gait"
        time.sleep(2.5)  # at least one whole 1-s trial (paced to the clock) is shown
        viewer.send_signal(signal.SIGINT)
        out, err = viewer.communicate(timeout=60)
    finally:
        if viewer.poll() is None:
            viewer.kill()
            viewer.wait()
    assert viewer.returncode == 0, err
    assert "Traceback" not in err
    evaluated = run_cli("evaluate", str(genome), "--preset", "fast", "--duration", "1", "--json")
    fitness = json.loads(evaluated.stdout)["fitness"]
    assert out.startswith(f"fitness: {fitness:.4f} m (")
