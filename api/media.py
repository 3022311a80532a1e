"""Pictures and gait videos of stored robots, rendered once and kept on disk.

A still costs one frame and is drawn inside its request; a video of a 30-s trial costs
minutes (``robofarm bench render``), so it is drawn in the background, one at a time
(the farm's CPUs are for evolution), while the request is answered "rendering, ask again"
(the route's 202). Each file's name carries a digest of everything that decides its
pixels (genome, controller, physics, view), so a cache directory shared by databases, or
kept across a database recreated with other runs, never serves another robot's picture.
Files are written whole or not at all (``worker.render``), so a file there is a finished
one. Errors are ``RenderError``; this module knows no HTTP.
"""

from __future__ import annotations

import hashlib
import json
import os
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

from sqlalchemy import URL

from robofarm import db, robot
from robofarm.coordinator.stored import StoredTrial
from robofarm.worker.render import RenderError, View, check_gl, render_still, render_video
from robofarm.worker.simulation import simulator_for

__all__ = [
    "ENV_MEDIA_DIR",
    "MediaStore",
    "Rendering",
    "default_media_dir",
]

ENV_MEDIA_DIR = "ROBOFARM_MEDIA_DIR"
RENDER_VERSION = 1
"""Part of every digest: raise it when the drawing changes, so old files are not served."""


def default_media_dir(url: str | URL | None) -> Path:
    """``$ROBOFARM_MEDIA_DIR``, else beside a SQLite file (``runs.sqlite`` ->
    ``runs-media/``), else a per-user cache directory per database (PostgreSQL, or an
    in-memory SQLite)."""
    configured = os.environ.get(ENV_MEDIA_DIR)
    if configured:
        return Path(configured)
    parsed = db.parse_url(url)
    path = parsed.database
    if parsed.get_backend_name() == "sqlite" and path and path != ":memory:":
        file = Path(path).expanduser().resolve()
        return file.with_name(f"{file.stem}-media")
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    shown = parsed.render_as_string(hide_password=True)
    return cache / "robofarm" / "media" / hashlib.sha256(shown.encode()).hexdigest()[:16]


@dataclass(frozen=True, slots=True)
class Rendering:
    """A video not ready yet: drawn now (``frames_done`` of ``frames``) or queued."""

    queued: bool
    frames_done: int
    frames: int
    seconds: float


@dataclass(slots=True)
class _Job:
    future: Future[Path]
    started: float
    frames_done: int = 0
    frames: int = 0
    running: bool = False


class _Abandoned(Exception):
    """The server stopped mid-video: ends the drawing from its progress callback."""


class MediaStore:
    """The cache directory and the one background worker that draws videos into it."""

    def __init__(self, *, directory: Path, still: View, video: View) -> None:
        if not isinstance(directory, Path):
            raise ValueError(f"directory: must be a Path, got {directory!r}")
        self.directory = directory
        self.still_view = still
        self.video_view = video
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="robofarm-video")
        self._lock = threading.Lock()
        self._stills = threading.Lock()  # one still at a time: one GL context per request
        self._jobs: dict[str, _Job] = {}
        self._failed: dict[str, str] = {}
        self._closed = threading.Event()

    def close(self) -> None:
        """Stop the worker: a video being drawn is abandoned at its next frame (its
        temporary file removed), queued ones dropped, and the worker thread joined, so a
        stopping server never waits minutes for a video nobody will see; the next server
        draws them again on request."""
        self._closed.set()
        self._pool.shutdown(wait=True, cancel_futures=True)

    def still(self, name: str, trial: StoredTrial) -> Path:
        """The robot's still, drawn now if it is not on disk. ``name`` names its file."""
        path = self._path(name, trial, self.still_view, ".png", params=False)
        if path.is_file():
            return path
        with self._stills:
            if not path.is_file():
                sim = simulator_for(robot.develop(trial.genome), trial.preset)
                render_still(sim, out=path, view=self.still_view)
        return path

    def video(self, name: str, trial: StoredTrial) -> Path | Rendering:
        """The robot's gait video if it is on disk; else where its rendering stands,
        started now if nobody asked for it before. Raises ``RenderError`` when drawing it
        failed (no GL), as it will again until the server restarts."""
        path = self._path(name, trial, self.video_view, ".mp4", params=True)
        key = path.name
        if path.is_file():
            return path
        with self._lock:
            if key in self._failed:
                raise RenderError(self._failed[key])
            job = self._jobs.get(key)
            if job is None:
                check_gl()  # a 503 at once where nothing can be drawn, not a 202 first
                job = _Job(future=Future(), started=time.monotonic())
                job.future = self._pool.submit(self._draw, job, path, trial)
                self._jobs[key] = job
            if job.future.done():
                del self._jobs[key]
                error = job.future.exception()
                if isinstance(error, RenderError):
                    self._failed[key] = str(error)
                    raise RenderError(str(error))
                if error is not None:
                    raise error
                return path
            return Rendering(
                queued=not job.running,
                frames_done=job.frames_done,
                frames=job.frames,
                seconds=time.monotonic() - job.started,
            )

    def _draw(self, job: _Job, path: Path, trial: StoredTrial) -> Path:
        job.running = True

        def progress(done: int, total: int) -> None:
            if self._closed.is_set():
                raise _Abandoned
            job.frames_done, job.frames = done, total

        sim = simulator_for(robot.develop(trial.genome), trial.preset)
        render_video(sim, trial.params, out=path, view=self.video_view, on_frame=progress)
        return path

    def _path(
        self, name: str, trial: StoredTrial, view: View, suffix: str, *, params: bool
    ) -> Path:
        facts = {
            "version": RENDER_VERSION,
            "genome": robot.to_dict(trial.genome),
            "params": list(trial.params) if params else None,
            "preset": asdict(trial.preset),
            "view": asdict(view),
        }
        digest = hashlib.sha256(json.dumps(facts, sort_keys=True).encode()).hexdigest()[:16]
        return self.directory / f"{name}-{digest}{suffix}"
