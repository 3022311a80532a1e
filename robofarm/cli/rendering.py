"""``robofarm render``: a still of a robot's body and a video of its gait, from a genome
file or from a stored robot, with the fitness of the trial the video shows.

The fitness printed is the one the recorded trial scored (``robofarm.worker.render``
records through the evaluating simulator), so it equals ``robofarm evaluate``'s for the
same genome, parameters and physics, and a stored robot's recorded fitness: if they ever
differed, the picture would not be of the robot that was scored.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from robofarm import robot
from robofarm.worker.presets import PhysicsPreset
from robofarm.worker.render import View, render_still, render_video
from robofarm.worker.simulation import simulator_for

__all__ = ["RenderJob", "render_command"]


@dataclass(frozen=True, slots=True, kw_only=True)
class RenderJob:
    """What to draw: the genome with its controller under its physics, and where to."""

    genome: robot.Genome
    params: tuple[float, ...]
    preset: PhysicsPreset
    view: View
    still: Path | None
    video: Path | None
    recorded: float | None = None
    """A stored robot's fitness in its run, printed beside the video's for comparison."""

    def __post_init__(self) -> None:
        if self.still is None and self.video is None:
            raise ValueError("still, video: at least one of them must be given")


def render_command(job: RenderJob, *, progress: bool = True) -> dict[str, object]:
    """Draw ``job``; the report (and its ``text`` for people) of what was written."""
    body = robot.develop(job.genome)
    sim = simulator_for(body, job.preset)
    view = job.view
    report: dict[str, object] = {
        "preset": job.preset.name,
        "terrain": job.preset.terrain,
        "duration_s": job.preset.duration,
        "camera": view.camera,
        "size": [view.width, view.height],
    }
    lines: list[str] = []
    if body.unbuilt:
        lines.append(f"note: {robot.describe_unbuilt(body.unbuilt)}")
    if job.still is not None:
        still = render_still(sim, out=job.still, view=view)
        report["still"] = str(still.path)
        report["still_seconds"] = round(still.seconds, 3)
        lines.append(f"wrote {still.path} ({view.width}x{view.height}, the body at its start)")
    if job.video is not None:
        video = render_video(sim, job.params, out=job.video, view=view, progress=progress)
        outcome = video.evaluation
        report.update(
            video=str(video.path),
            frames=video.frames,
            fps=view.fps,
            video_seconds=round(video.seconds, 3),
            fitness=outcome.fitness,
            displacement=outcome.displacement,
            zeroed_by=outcome.zeroed_by,
            unstable=outcome.unstable,
        )
        lines.append(
            f"wrote {video.path} ({video.frames} frames at {view.fps:g} fps, "
            f"{view.width}x{view.height}, {view.camera} camera, {job.preset.name} physics, "
            f"{job.preset.duration:g} s)"
        )
        if outcome.zeroed_by is not None:
            lines.append(
                f"zeroed by the {outcome.zeroed_by} rule "
                f"(forward displacement {outcome.displacement:.4f} m)"
            )
        line = f"fitness: {outcome.fitness:.4f} m"
        if job.recorded is not None:
            report["recorded_fitness"] = job.recorded
            same = "the same" if job.recorded == outcome.fitness else "DIFFERENT"
            line += f" (recorded in the run: {job.recorded:.4f} m, {same})"
        lines.append(line)
    report["text"] = "\n".join(lines)
    return report
