"""Drawing a robot's trial: a still of its body on the terrain and a video of its gait.

What is drawn is the evaluation itself, not a replay of it: the video is recorded through
a ``FrameHook`` on the very ``Simulator`` run that scores the robot, so the fitness it
reports is ``evaluate``'s bit for bit, and a gait that looks wrong is the gait that was
scored. MuJoCo's own offscreen ``Renderer`` draws it (headless through EGL or OSMesa,
``robofarm.worker.glenv``). The start and the end of the walk, and the path of the core so far,
are drawn as extra geoms of the rendering scene only (``mjvScene`` user geoms), so the
physics model is the evaluated one. Frames are written as they are drawn, so a 30-s video
never holds more than one frame in memory.

Needs the ``render`` extra (imageio, imageio-ffmpeg, Pillow) for the files; without it,
or without a working OpenGL, a ``RenderError`` says in one line what is missing.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import mujoco
import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from robofarm.worker import glenv
from robofarm.worker.simulation import Evaluation, FrameHook, Simulator

if TYPE_CHECKING:
    from collections.abc import Callable

__all__ = [
    "CAMERAS",
    "RenderError",
    "Still",
    "Video",
    "View",
    "check_gl",
    "frame_steps",
    "make_renderer",
    "render_still",
    "render_video",
    "start_data",
]

Camera = Literal["track", "side", "top"]
CAMERAS: tuple[str, ...] = ("track", "side", "top")
FloatArray = npt.NDArray[np.float64]
Image = npt.NDArray[np.uint8]

_START_RGBA = (0.15, 0.75, 0.25, 1.0)
_END_RGBA = (0.85, 0.15, 0.15, 1.0)
_PATH_RGBA = (1.0, 0.85, 0.1, 0.9)
_MAX_PATH_SEGMENTS = 200
_FOVY = 45.0  # degrees: MuJoCo's default free camera


class RenderError(ValueError):
    """Rendering is impossible here (no OpenGL, the ``render`` extra missing): one line
    naming what to set or install; the command line exits 2 with it, the API answers 503."""


@dataclass(frozen=True, slots=True, kw_only=True)
class View:
    """How a trial is drawn: the picture's size in pixels, the camera, frames per second.

    Sizes are even (H.264 in the yuv420p every browser plays needs them so) and the fps
    at most 120 (a frame per 8 ms of simulated time is already slow motion's job).
    """

    width: int = 640
    height: int = 480
    camera: Camera = "track"
    fps: float = 30.0

    def __post_init__(self) -> None:
        for name, value in (("width", self.width), ("height", self.height)):
            if not 16 <= value <= 4096 or value % 2:
                raise ValueError(f"{name}: must be an even number of pixels in [16, 4096]")
        if self.camera not in CAMERAS:
            raise ValueError(f"camera: must be one of {', '.join(CAMERAS)}, got {self.camera!r}")
        if not 1.0 <= self.fps <= 120.0:
            raise ValueError(f"fps: must lie in [1, 120], got {self.fps}")


@dataclass(frozen=True, slots=True)
class Still:
    """A picture written, and the wall time it took (GL context, one frame, PNG)."""

    path: Path
    seconds: float


@dataclass(frozen=True, slots=True)
class Video:
    """A video written: its frames, the trial it shows (``evaluation.fitness`` is the
    robot's fitness), and the wall time spent drawing and encoding it."""

    path: Path
    frames: int
    evaluation: Evaluation
    seconds: float


def frame_steps(sim: Simulator, fps: float) -> tuple[int, ...]:
    """The simulation steps a video at ``fps`` shows: t = k / fps from the start to the
    end of the trial, both included (a 1-s trial at 30 fps is 31 frames)."""
    total = sim.schedule.steps
    per_frame = 1.0 / (fps * sim.preset.timestep)
    count = round(sim.preset.duration * fps)
    steps = sorted({min(total, round(k * per_frame)) for k in range(count + 1)})
    return tuple(steps)


def _imageio() -> Any:
    """imageio's v2 API (its ffmpeg writer), or the one line saying how to get it."""
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (imageio's ffmpeg writer needs it)
    except ImportError:
        raise RenderError(
            "rendering needs the render extra: "
            "pip install -c requirements.lock -e '.[render]' "
            "(imageio, imageio-ffmpeg, pillow)"
        ) from None
    return imageio


def _gl_errors() -> tuple[type[BaseException], ...]:
    """What MuJoCo's GL contexts raise when they cannot be made (PyOpenGL's own errors,
    EGL or OSMesa libraries missing, no display for GLFW)."""
    errors: list[type[BaseException]] = [ImportError, RuntimeError, OSError, AttributeError]
    try:
        from OpenGL import error as gl_error

        errors.append(gl_error.Error)
    except ImportError:
        pass
    return tuple(errors)


def _gl_problem() -> str | None:
    refused = glenv.refused()
    if refused is not None:
        return f"MUJOCO_GL={refused!r} is not a backend MuJoCo knows (use egl, osmesa or glfw)"
    if not hasattr(mujoco, "Renderer"):
        return f"MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}: MuJoCo's renderer is disabled"
    return None


def _gl_hint(reason: str) -> str:
    backend = os.environ.get("MUJOCO_GL") or "glfw (unset)"
    first = (reason.strip().splitlines() or ["unknown error"])[0]
    return (
        f"cannot render with MUJOCO_GL={backend}: {first[:160]} (headless: install EGL "
        "(libegl1) or OSMesa (libosmesa6) and set MUJOCO_GL=egl or MUJOCO_GL=osmesa)"
    )


def check_gl() -> None:
    """Raise the ``RenderError`` that drawing would, where that is known without making
    a GL context (``MUJOCO_GL`` refused or disabled; the extra missing): for callers that
    would otherwise only find out in the background."""
    _imageio()
    problem = _gl_problem()
    if problem is not None:
        raise RenderError(f"cannot render: {problem}")


def make_renderer(model: mujoco.MjModel, view: View) -> mujoco.Renderer:
    """MuJoCo's offscreen renderer for ``view``'s size, after checking OpenGL can load (the
    report's robots figure aims its own camera through it)."""
    check_gl()
    # The offscreen buffer is part of the model's visual options, which no physics reads.
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, view.width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, view.height)
    model.vis.headlight.diffuse[:] = 0.35  # the model's light shines from above already
    model.vis.headlight.ambient[:] = 0.25
    try:
        return mujoco.Renderer(model, height=view.height, width=view.width)
    except _gl_errors() as error:
        raise RenderError(_gl_hint(str(error) or type(error).__name__)) from None


class _Painter:
    """One renderer over one robot: places the camera and adds the markers each frame."""

    def __init__(self, sim: Simulator, view: View, *, end: FloatArray | None) -> None:
        self.sim, self.view, self.end = sim, view, end
        start = start_data(sim)
        core = sim.robot.core_body
        self.start: FloatArray = start.xpos[core].copy()
        self.radius = _robot_radius(sim.robot.model, start, core)
        self.path: list[FloatArray] = []
        self.renderer = make_renderer(sim.robot.model, view)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE

    def close(self) -> None:
        self.renderer.close()

    def draw(self, data: mujoco.MjData) -> Image:
        core: FloatArray = data.xpos[self.sim.robot.core_body].copy()
        self.path.append(core)
        self._aim(core)
        self.renderer.update_scene(data, camera=self.camera)
        scene = self.renderer.scene
        self._marker(scene, self.start, _START_RGBA)
        if self.end is not None:
            self._marker(scene, self.end, _END_RGBA)
        self._path(scene)
        image: Image = self.renderer.render()
        return image

    def _aim(self, core: FloatArray) -> None:
        cam, view = self.camera, self.view
        near = max(0.6, 4.0 * self.radius)
        if view.camera == "track":
            cam.lookat[:] = core
            cam.distance, cam.azimuth, cam.elevation = near, 135.0, -25.0
            return
        # side and top stay put and frame the whole walk: the start, the end, the robot.
        points = [self.start, core] + ([] if self.end is None else [self.end])
        low, high = np.min(points, axis=0), np.max(points, axis=0)
        centre = (low + high) / 2.0
        aspect = view.width / view.height
        half = math.tan(math.radians(_FOVY) / 2.0)
        if view.camera == "side":
            span = max((high[0] - low[0]) / aspect, high[2] - low[2]) / 2.0 + 2.0 * self.radius
            cam.lookat[:] = centre
            cam.distance, cam.azimuth, cam.elevation = max(near, span / half), 90.0, -10.0
        else:
            span = max((high[0] - low[0]) / aspect, high[1] - low[1]) / 2.0 + 2.0 * self.radius
            cam.lookat[:] = centre
            cam.distance, cam.azimuth, cam.elevation = max(near, span / half), 90.0, -89.5

    def _marker(self, scene: mujoco.MjvScene, at: FloatArray, rgba: Sequence[float]) -> None:
        """A stake beside where the core was, on the far side from the cameras (+y), so
        that it never hides the robot: a pole through the ground and a ball on top."""
        foot = at + np.array([0.0, self.radius + 0.05, -0.3])
        top = at + np.array([0.0, self.radius + 0.05, 0.2])
        pole = _add_geom(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, [0.008, 0.25, 0.0], at, rgba)
        if pole is not None:
            mujoco.mjv_connector(pole, mujoco.mjtGeom.mjGEOM_CYLINDER, 0.008, foot, top)
        _add_geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, [0.03, 0.0, 0.0], top, rgba)

    def _path(self, scene: mujoco.MjvScene) -> None:
        points = self.path
        if len(points) < 2:
            return
        stride = max(1, math.ceil((len(points) - 1) / _MAX_PATH_SEGMENTS))
        chosen = [*points[::stride], points[-1]]
        for a, b in pairwise(chosen):
            if np.allclose(a, b):
                continue
            segment = _add_geom(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, [0.006, 0, 0], a, _PATH_RGBA)
            if segment is None:
                return
            mujoco.mjv_connector(segment, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.006, a, b)


def _add_geom(
    scene: mujoco.MjvScene, kind: int, size: Sequence[float], pos: FloatArray, rgba: Sequence[float]
) -> mujoco.MjvGeom | None:
    """A geom of the picture only; None when the scene is full (the robot comes first)."""
    if scene.ngeom >= scene.maxgeom:
        return None
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        geom,
        kind,
        np.asarray(size, dtype=np.float64),
        np.asarray(pos, dtype=np.float64),
        np.eye(3).ravel(),
        np.asarray(rgba, dtype=np.float32),
    )
    scene.ngeom += 1
    return geom


def start_data(sim: Simulator) -> mujoco.MjData:
    """The robot at its start, positions computed, in data of its own (the simulator's
    may be mid-trial, and v1 computes none before its first step)."""
    model = sim.robot.model
    data = mujoco.MjData(model)
    data.qpos[:] = sim.robot.start_qpos
    mujoco.mj_forward(model, data)
    return data


def _robot_radius(model: mujoco.MjModel, data: mujoco.MjData, core: int) -> float:
    """How far the robot reaches from its core, for a camera distance that fits any body."""
    robot = model.geom_bodyid != 0
    reach = np.linalg.norm(data.geom_xpos[robot] - data.xpos[core], axis=1)
    return float(np.max(reach + model.geom_rbound[robot])) if robot.any() else 0.2


def _written(out: Path, write: Callable[[Path], None]) -> None:
    """Whole file or nothing: a killed render never leaves a truncated picture to be
    served from a cache. The suffix stays last, since ffmpeg picks the format by it."""
    out.parent.mkdir(parents=True, exist_ok=True)
    temporary = out.with_name(f".{out.stem}.{os.getpid()}.{threading.get_ident()}{out.suffix}")
    try:
        write(temporary)
        os.replace(temporary, out)
    finally:
        temporary.unlink(missing_ok=True)


def render_still(sim: Simulator, *, out: Path | str, view: View) -> Still:
    """A PNG of the robot standing at its start on the terrain (the body as built), the
    start marked. Nothing is simulated, so a still costs one frame."""
    imageio = _imageio()
    started = time.perf_counter()
    painter = _Painter(sim, view, end=None)
    try:
        image = painter.draw(start_data(sim))
    finally:
        painter.close()
    path = Path(out)
    _written(path, lambda target: imageio.imwrite(target, image, format="PNG"))
    return Still(path=path, seconds=time.perf_counter() - started)


def render_video(
    sim: Simulator,
    params: Sequence[float] | FloatArray,
    *,
    out: Path | str,
    view: View,
    progress: bool = False,
    on_frame: Callable[[int, int], None] | None = None,
) -> Video:
    """An H.264 MP4 of the trial with ``params``, the camera per ``view``.

    The trial is simulated twice: once plainly, for where the walk ends (marked from the
    first frame on), then with the frame hook; both give the same numbers, and the second
    one's evaluation is returned. A robot without hinges stands still for the whole video.
    ``on_frame(done, total)`` follows the drawing (the API's "rendering 120 of 751").
    """
    imageio = _imageio()
    started = time.perf_counter()
    first = sim.evaluate(params)
    end: FloatArray = sim.data.xpos[sim.robot.core_body].copy()
    if sim.robot.model.nu == 0:
        end = start_data(sim).xpos[sim.robot.core_body].copy()
    steps = frame_steps(sim, view.fps)
    path = Path(out)
    painter = _Painter(sim, view, end=end)
    bar = tqdm(total=len(steps), desc="frames", unit="frame", disable=not progress, leave=False)
    drawn = 0

    def tick() -> None:
        bar.update(1)
        if on_frame is not None:
            on_frame(drawn, len(steps))

    def record(target: Path) -> Evaluation:
        nonlocal drawn
        writer = imageio.get_writer(
            target,
            format="FFMPEG",
            mode="I",
            fps=view.fps,
            codec="libx264",
            pixelformat="yuv420p",
            macro_block_size=2,
            ffmpeg_log_level="error",
            output_params=["-movflags", "+faststart"],
        )
        try:

            def on_frame(k: int, data: mujoco.MjData) -> None:
                nonlocal drawn
                writer.append_data(painter.draw(start_data(sim) if steps[k] == 0 else data))
                drawn += 1
                tick()

            if sim.robot.model.nu == 0:
                still = painter.draw(start_data(sim))
                for _ in steps:
                    writer.append_data(still)
                    drawn += 1
                    tick()
                return first
            return sim.evaluate(params, frames=FrameHook(steps=steps, on_frame=on_frame))
        finally:
            writer.close()

    outcome: list[Evaluation] = []
    try:
        _written(path, lambda target: outcome.append(record(target)))
    finally:
        bar.close()
        painter.close()
    return Video(
        path=path, frames=drawn, evaluation=outcome[0], seconds=time.perf_counter() - started
    )
