"""``robofarm bench render``: what a picture and a video of a robot cost here.

The figures a user plans with: seconds per still (a GL context, one frame, the PNG: what
the API spends inside a thumbnail's request) and wall seconds per second of video (the
trial simulated twice, every frame drawn and encoded: what a gait video in the dashboard
waits for), both at 640x480 on the bench robot (``common.bench_robot``) under ``fast``.
The render share says how much of a video is drawing rather than physics. It also times
the API's store asked twice for the same still: drawn, then served from disk.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

from robofarm import robot
from robofarm.bench.common import bench_robot
from robofarm.worker.presets import FAST, PhysicsPreset
from robofarm.worker.render import View, render_still, render_video
from robofarm.worker.simulation import simulator_for

__all__ = ["bench_render"]


def bench_render(
    *,
    repeats: int = 5,
    video_seconds: float = 2.0,
    seed: int = 0,
    size: tuple[int, int] = (640, 480),
) -> dict[str, object]:
    """Time ``repeats`` stills and one video of ``video_seconds`` simulated seconds."""
    if repeats < 1:
        raise ValueError(f"repeats: must be at least 1, got {repeats}")
    if video_seconds <= 0:
        raise ValueError(f"video_seconds: must be > 0, got {video_seconds}")
    genome = bench_robot(seed=seed)
    params = robot.parameters(genome)
    preset = FAST.with_duration(video_seconds)
    sim = simulator_for(robot.develop(genome), preset)
    view = View(width=size[0], height=size[1])
    with tempfile.TemporaryDirectory(prefix="robofarm-bench-render-") as tmp:
        stills = [
            render_still(sim, out=Path(tmp) / f"still{i}.png", view=view).seconds
            for i in range(repeats)
        ]
        started = time.perf_counter()
        plain = sim.evaluate(params)
        simulation = time.perf_counter() - started
        video = render_video(sim, params, out=Path(tmp) / "gait.mp4", view=view)
        megabytes = video.path.stat().st_size / 1e6
        cache = _cache_effect(Path(tmp) / "media", genome, params, preset, view)
    if video.evaluation.fitness != plain.fitness:
        raise RuntimeError("render: the recorded trial's fitness is not the evaluation's")
    per_second = video.seconds / video_seconds
    return {
        "size": f"{view.width}x{view.height}",
        "camera": view.camera,
        "fps": view.fps,
        "preset": preset.name,
        "robot_seed": seed,
        "still_seconds": round(statistics.median(stills), 4),
        "still_seconds_all": [round(s, 4) for s in stills],
        "video_trial_seconds": video_seconds,
        "video_frames": video.frames,
        "video_wall_seconds": round(video.seconds, 3),
        "video_seconds_per_trial_second": round(per_second, 3),
        "frame_seconds": round(video.seconds / video.frames, 4),
        "video_30s_trial_minutes": round(per_second * 30.0 / 60.0, 2),
        "simulation_share": round(2 * simulation / video.seconds, 4),
        "video_megabytes_per_trial_second": round(megabytes / video_seconds, 3),
        "fitness_equal": True,
        **cache,
    }


def _cache_effect(
    directory: Path,
    genome: robot.Genome,
    params: tuple[float, ...],
    preset: PhysicsPreset,
    view: View,
) -> dict[str, object]:
    """The API's store asked twice for one still: drawn, then found on disk."""
    from robofarm.api.media import MediaStore
    from robofarm.coordinator.stored import StoredTrial

    store = MediaStore(directory=directory, still=view, video=view)
    trial = StoredTrial(genome=genome, params=params, preset=preset, learned=False)
    try:
        timings = []
        for _ in range(2):
            started = time.perf_counter()
            store.still("bench", trial)
            timings.append(time.perf_counter() - started)
    finally:
        store.close()
    return {
        "api_still_first_seconds": round(timings[0], 4),
        "api_still_cached_seconds": round(timings[1], 5),
        "api_cache_speedup": round(timings[0] / timings[1], 1),
    }
