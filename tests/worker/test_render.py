"""Drawing a trial: the frame hook leaves it unchanged, a still shows the robot, a video
has its frames and decodes, and a machine without GL or without the extra is one line."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from robofarm import robot
from robofarm.robot import Brick, Core, Genome, Hinge
from robofarm.worker import render
from robofarm.worker.presets import FAST, PAPER, PAPER_V1, PhysicsPreset
from robofarm.worker.render import RenderError, View, frame_steps, render_still, render_video
from robofarm.worker.simulation import FrameHook, evaluate_genome, simulator_for

TINY = Genome(core=Core(front=Hinge(front=Brick()), back=Hinge(front=Brick())))
SMALL = View(width=160, height=120)
PARAMS = (1.0, 0.0, 1.0, 0.5)


@pytest.mark.parametrize("preset", [FAST, PAPER, PAPER_V1], ids=lambda p: p.name)
def test_a_frame_hook_changes_nothing_in_the_trial(preset: PhysicsPreset) -> None:
    sim = simulator_for(robot.develop(TINY), preset.with_duration(1.0))
    plain = sim.evaluate(PARAMS)
    plain_qpos = sim.data.qpos.copy()
    seen: list[tuple[int, float]] = []
    steps = [0, 7, 33, 40, 41, sim.schedule.steps]
    hook = FrameHook(steps=steps, on_frame=lambda k, data: seen.append((k, data.time)))
    hooked = sim.evaluate(PARAMS, frames=hook)
    assert (hooked.fitness, hooked.displacement) == (plain.fitness, plain.displacement)
    assert np.array_equal(sim.data.qpos, plain_qpos)
    assert [k for k, _ in seen] == list(range(len(steps)))
    # each frame sees the state at its step (time is the running sum of the timestep)
    assert [round(t / preset.timestep) for _, t in seen] == steps


def test_a_frame_hook_refuses_steps_out_of_order() -> None:
    with pytest.raises(ValueError, match="steps:"):
        FrameHook(steps=[3, 2], on_frame=lambda k, data: None)


def test_a_still_shows_the_robot_over_the_empty_scene(tmp_path: Path) -> None:
    sim = simulator_for(robot.develop(TINY), FAST.with_duration(1.0))
    still = render_still(sim, out=tmp_path / "robot.png", view=SMALL)
    picture = iio.imread(still.path)
    assert picture.shape == (120, 160, 3)
    model = sim.robot.model
    model.geom_rgba[model.geom_bodyid != 0, 3] = 0.0  # the robot invisible: the scene alone
    empty = iio.imread(render_still(sim, out=tmp_path / "empty.png", view=SMALL).path)
    differs = np.any(np.abs(picture.astype(int) - empty.astype(int)) > 30, axis=2)
    assert differs.sum() > 300  # the robot's pixels
    rows, cols = np.nonzero(differs)
    assert 30 < rows.mean() < 90 and 40 < cols.mean() < 120  # in the middle: tracked
    core_yellow = (picture[..., 0] > 150) & (picture[..., 1] > 120) & (picture[..., 2] < 90)
    assert core_yellow.sum() > 10


def test_a_one_second_video_has_its_frames_and_decodes(tmp_path: Path) -> None:
    sim = simulator_for(robot.develop(TINY), FAST.with_duration(1.0))
    video = render_video(sim, PARAMS, out=tmp_path / "gait.mp4", view=SMALL)
    assert video.frames == 31 == len(frame_steps(sim, 30.0))  # t = 0, 1/30, ..., 1 s
    frames = iio.imread(video.path)
    assert frames.shape == (31, 120, 160, 3)
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).max() > 50  # it moved
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind


def test_the_fitness_recorded_with_a_video_is_evaluates(tmp_path: Path) -> None:
    preset = PAPER.with_duration(1.0)
    sim = simulator_for(robot.develop(TINY), preset)
    video = render_video(
        sim,
        PARAMS,
        out=tmp_path / "gait.mp4",
        view=View(width=160, height=120, camera="side", fps=10),
    )
    expected = evaluate_genome(TINY, preset, params=PARAMS)
    assert video.evaluation.fitness == expected.fitness
    assert video.evaluation.displacement == expected.displacement
    assert video.frames == 11


def test_a_robot_without_hinges_makes_a_still_video(tmp_path: Path) -> None:
    sim = simulator_for(robot.develop(Genome(core=Core(front=Brick()))), FAST.with_duration(1.0))
    video = render_video(sim, (), out=tmp_path / "still.mp4", view=View(width=32, height=32))
    assert video.frames == 31 and video.evaluation.fitness == 0.0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"width": 161}, "width"),
        ({"height": 8}, "height"),
        ({"camera": "front"}, "camera"),
        ({"fps": 0.5}, "fps"),
    ],
)
def test_a_bad_view_names_its_field(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=f"^{field}:"):
        View(**kwargs)  # type: ignore[arg-type]


def test_without_the_extra_rendering_says_how_to_get_it(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setitem(sys.modules, "imageio.v2", None)
    sim = simulator_for(robot.develop(TINY), FAST.with_duration(1.0))
    with pytest.raises(
        RenderError, match=re.escape("pip install -c requirements.lock -e '.[render]'")
    ):
        render_still(sim, out=tmp_path / "x.png", view=SMALL)


@pytest.mark.parametrize("value", ["bogus", "osmesa-missing"])
def test_an_impossible_gl_is_one_line_naming_mujoco_gl(tmp_path: Path, value: str) -> None:
    env = {"PATH": "/usr/bin:/bin", "MUJOCO_GL": value}
    if value == "osmesa-missing":
        env["MUJOCO_GL"] = "osmesa"
        if _loads("libOSMesa.so.8"):
            pytest.skip("OSMesa is installed here")
    code = (
        "from robofarm.robot import Brick, Core, Genome, develop\n"
        "from robofarm.worker.presets import FAST\n"
        "from robofarm.worker.render import RenderError, View, render_still\n"
        "from robofarm.worker.simulation import simulator_for\n"
        "sim = simulator_for(develop(Genome(core=Core(front=Brick()))), FAST)\n"
        "try:\n"
        f"    render_still(sim, out={str(tmp_path / 'x.png')!r}, view=View(width=32, height=32))\n"
        "except RenderError as error:\n"
        "    print(error)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == 1 and "MUJOCO_GL" in lines[0], out.stdout
    assert not (tmp_path / "x.png").exists()


def test_headless_machines_get_egl_when_nothing_is_set() -> None:
    code = "import os, robofarm; print(os.environ.get('MUJOCO_GL'))"
    out = subprocess.run(
        [sys.executable, "-c", code],
        env={"PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        check=True,
    )
    expected = "egl" if _loads("libEGL.so.1") else "osmesa" if _loads("libOSMesa.so.8") else "None"
    assert out.stdout.strip() == expected
    shown = subprocess.run(
        [sys.executable, "-c", code],
        env={"PATH": "/usr/bin:/bin", "DISPLAY": ":0"},
        capture_output=True,
        text=True,
        check=True,
    )
    assert shown.stdout.strip() == "None"  # a display keeps MuJoCo's default


def test_the_physics_model_is_not_touched_by_drawing(tmp_path: Path) -> None:
    sim = simulator_for(robot.develop(TINY), FAST.with_duration(1.0))
    before = (sim.robot.model.ngeom, sim.robot.model.nbody, sim.robot.model.nsite)
    render_still(sim, out=tmp_path / "a.png", view=SMALL)
    assert (sim.robot.model.ngeom, sim.robot.model.nbody, sim.robot.model.nsite) == before
    assert render.CAMERAS == ("track", "side", "top")


def _loads(name: str) -> bool:
    import ctypes

    try:
        ctypes.CDLL(name)
    except OSError:
        return False
    return True


@pytest.mark.parametrize("backend", ["egl", "osmesa"])
def test_each_headless_backend_draws_the_robot(tmp_path: Path, backend: str) -> None:
    """EGL is the default headless backend, OSMesa the fallback where EGL cannot load:
    each, in a process of its own (MuJoCo reads ``MUJOCO_GL`` once), draws the robot."""
    library = {"egl": "libEGL.so.1", "osmesa": "libOSMesa.so.8"}[backend]
    if not _loads(library):
        pytest.skip(f"{library} is not installed (tests/run installs it)")
    code = (
        "import sys\n"
        "from robofarm.robot import Brick, Core, Genome, Hinge, develop\n"
        "from robofarm.worker.presets import FAST\n"
        "from robofarm.worker.render import View, render_still\n"
        "from robofarm.worker.simulation import simulator_for\n"
        "genome = Genome(core=Core(front=Hinge(front=Brick()), back=Hinge(front=Brick())))\n"
        "sim = simulator_for(develop(genome), FAST.with_duration(1.0))\n"
        "view = View(width=160, height=120)\n"
        "render_still(sim, out=sys.argv[1] + '/robot.png', view=view)\n"
        "model = sim.robot.model\n"
        "model.geom_rgba[model.geom_bodyid != 0, 3] = 0.0\n"
        "render_still(sim, out=sys.argv[1] + '/empty.png', view=view)\n"
        "import mujoco.gl_context as gl\n"
        "print(gl.GLContext.__module__)\n"
    )
    env = {"PATH": "/usr/bin:/bin", "MUJOCO_GL": backend}
    out = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [f"mujoco.{backend}"]  # that backend, no other, drew it
    picture = iio.imread(tmp_path / "robot.png")
    empty = iio.imread(tmp_path / "empty.png")
    differs = np.any(np.abs(picture.astype(int) - empty.astype(int)) > 30, axis=2)
    assert differs.sum() > 300
    core_yellow = (picture[..., 0] > 150) & (picture[..., 1] > 120) & (picture[..., 2] < 90)
    assert core_yellow.sum() > 10
