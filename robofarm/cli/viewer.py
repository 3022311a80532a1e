"""``robofarm view``: MuJoCo's interactive viewer with the robot's controller running.

An MJCF file opened in the viewer lies still, since the controller is not part of the
model. Here the evaluating simulator itself drives the viewer, through a frame hook at
60 frames per simulated second paced to the wall clock, so what moves on screen is the
trial ``robofarm evaluate`` scores; at its end the trial starts again, until the window
is closed or Ctrl-C (SIGINT) ends it the same way: the trials shown are reported, with no
traceback from inside GLFW.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import mujoco

from robofarm import robot
from robofarm.worker.presets import PhysicsPreset
from robofarm.worker.render import RenderError, frame_steps
from robofarm.worker.simulation import Evaluation, FrameHook, simulator_for

__all__ = ["FPS", "has_display", "view_command"]

FPS = 60.0


class _Closed(Exception):
    """The window was closed mid-trial: ends the trial from inside the frame hook."""


def has_display() -> bool:
    """Whether a window can open here (the viewer needs GLFW on a display)."""
    if sys.platform != "linux":
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


@contextmanager
def _interrupt_closes(closed: threading.Event) -> Iterator[None]:
    """SIGINT sets ``closed`` instead of raising ``KeyboardInterrupt`` wherever the main
    thread is (GLFW's calls included), in the main thread; elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, lambda *_: closed.set())
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def view_command(
    genome: robot.Genome, *, params: Sequence[float], preset: PhysicsPreset
) -> list[Evaluation]:
    """Show trials until the window closes; the evaluations of those that finished."""
    if not has_display():
        raise RenderError(
            "view: needs a display (DISPLAY is not set); headless, draw a video instead: "
            "robofarm render GENOME --video gait.mp4"
        )
    import mujoco.viewer

    sim = simulator_for(robot.develop(genome), preset)
    steps = frame_steps(sim, FPS)
    before = set(threading.enumerate())
    try:
        viewer = mujoco.viewer.launch_passive(sim.robot.model, sim.data)
    except (RuntimeError, OSError) as error:
        raise RenderError(f"view: cannot open MuJoCo's viewer: {error}") from None
    # The viewer draws in a daemon thread of its own. Closed from here (Ctrl-C), it tears
    # its window down in that thread; leaving before it has would let the interpreter's
    # exit run glfwTerminate under it (an X error, a hang or a segfault), so it is waited for.
    drawing = [t for t in threading.enumerate() if t not in before]
    finished: list[Evaluation] = []
    closed = threading.Event()
    with _interrupt_closes(closed), viewer:
        while viewer.is_running() and not closed.is_set():
            started = time.perf_counter()

            def show(_: int, data: mujoco.MjData, started: float = started) -> None:
                if closed.is_set() or not viewer.is_running():
                    raise _Closed
                viewer.sync()
                ahead = data.time - (time.perf_counter() - started)
                if ahead > 0:
                    time.sleep(ahead)

            try:
                finished.append(sim.evaluate(params, frames=FrameHook(steps=steps, on_frame=show)))
            except _Closed:
                break
    for thread in drawing:
        thread.join(timeout=10)
    return finished
