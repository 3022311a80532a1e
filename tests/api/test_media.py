"""A robot's still and gait video over the API: drawn once, then served from disk; a
video answers 202 while it is drawn; a server without GL answers 503 saying why."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import pytest
from fastapi.testclient import TestClient

from robofarm import db
from robofarm.api import create_app
from robofarm.api import media as media_module
from robofarm.api.media import MediaStore, default_media_dir
from robofarm.worker.render import View
from tests.api.conftest import drive_all, launch

STILL = View(width=160, height=120)
VIDEO = View(width=160, height=120, fps=10.0)


@pytest.fixture
def finished(sqlite_url: str) -> str:
    """A database holding one finished TINY run (1-s trials under fast)."""
    with TestClient(create_app(database_url=sqlite_url)) as client:
        launch(client)
    engine = db.make_engine(sqlite_url)
    drive_all(db.session_factory(engine))
    engine.dispose()
    return sqlite_url


def _store(tmp_path: Path) -> MediaStore:
    return MediaStore(directory=tmp_path / "media", still=STILL, video=VIDEO)


@pytest.fixture
def client(finished: str, tmp_path: Path) -> Iterator[TestClient]:
    with TestClient(create_app(database_url=finished, media=_store(tmp_path))) as test_client:
        yield test_client


def _best(client: TestClient) -> dict[str, Any]:
    best: dict[str, Any] = client.get("/runs/1/best?limit=1").json()[0]
    return best


def _counting(monkeypatch: pytest.MonkeyPatch, name: str) -> list[int]:
    """Count the calls of ``api.media``'s ``name`` (render_still or render_video)."""
    calls: list[int] = []
    real = getattr(media_module, name)

    def counted(*args: Any, **kwargs: Any) -> Any:
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(media_module, name, counted)
    return calls


def test_a_still_is_drawn_once_then_served_from_disk(
    client: TestClient, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = _counting(monkeypatch, "render_still")
    robot_id = _best(client)["robot_id"]
    first = client.get(f"/runs/1/robots/{robot_id}/image.png")
    assert first.status_code == 200, first.text
    assert first.headers["content-type"] == "image/png"
    assert iio.imread(first.content).shape == (120, 160, 3)
    files = list((tmp_path / "media").glob("*.png"))
    assert [f.name.startswith(f"run1-robot{robot_id}-") for f in files] == [True]
    second = client.get(f"/runs/1/robots/{robot_id}/image.png")
    assert second.status_code == 200 and second.content == first.content
    assert calls == [1]  # the second came from disk


def test_a_video_is_202_while_drawn_then_200_and_cached(
    client: TestClient, finished: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = _counting(monkeypatch, "render_video")
    best = _best(client)
    url = f"/runs/1/robots/{best['robot_id']}/video.mp4"
    first = client.get(url)
    assert first.status_code == 202, first.text
    assert first.headers["retry-after"] == "2"
    assert first.json()["status"] in ("queued", "rendering")
    deadline = time.monotonic() + 120
    response = first
    while response.status_code == 202 and time.monotonic() < deadline:
        time.sleep(0.2)
        response = client.get(url)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "video/mp4"
    assert iio.imread(response.content, extension=".mp4").shape == (11, 120, 160, 3)
    assert calls == [1]
    # another server over the same directory: no 202, no drawing, the file from disk
    with TestClient(create_app(database_url=finished, media=_store(tmp_path))) as again:
        cached = again.get(url)
        ranged = again.get(url, headers={"Range": "bytes=0-99"})
    assert cached.status_code == 200 and cached.content == response.content
    assert ranged.status_code == 206 and len(ranged.content) == 100  # a video element seeks
    assert calls == [1]


def test_unknown_robots_are_404_and_the_schema_documents_both(client: TestClient) -> None:
    assert client.get("/runs/1/robots/999/image.png").status_code == 404
    assert client.get("/runs/9/robots/0/video.mp4").json() == {"detail": "run 9: no such run"}
    paths = client.get("/openapi.json").json()["paths"]
    video = paths["/runs/{run_id}/robots/{robot_id}/video.mp4"]["get"]["responses"]
    assert {"200", "202", "404", "503"} <= set(video)


def test_without_gl_both_are_503_saying_why(finished: str, tmp_path: Path) -> None:
    code = (
        "import json, sys\n"
        "from pathlib import Path\n"
        "from fastapi.testclient import TestClient\n"
        "from robofarm.api import create_app\n"
        "from robofarm.api.media import MediaStore\n"
        "from robofarm.worker.render import View\n"
        f"store = MediaStore(directory=Path({str(tmp_path / 'gl')!r}), "
        "still=View(width=32, height=32), video=View(width=32, height=32))\n"
        f"with TestClient(create_app(database_url={finished!r}, media=store)) as c:\n"
        "    out = [c.get(f'/runs/1/robots/0/{n}') for n in ('image.png', 'video.mp4')]\n"
        "print(json.dumps([[r.status_code, r.json()] for r in out]))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        env={"PATH": "/usr/bin:/bin", "MUJOCO_GL": "bogus"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    for status, body in json.loads(out.stdout):
        assert status == 503
        assert "MUJOCO_GL" in body["detail"] and "\n" not in body["detail"]
    assert not list((tmp_path / "gl").glob("*"))


def test_the_media_directory_is_beside_sqlite_or_in_the_users_cache(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("ROBOFARM_MEDIA_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    beside = default_media_dir(f"sqlite:///{tmp_path / 'runs.sqlite'}")
    assert beside == (tmp_path / "runs-media").resolve()
    other = default_media_dir("postgresql+psycopg://u:secret@db.example/robofarm")
    assert other.parent == tmp_path / "cache" / "robofarm" / "media"
    assert other != default_media_dir("postgresql+psycopg://u:secret@db.example/other")
    monkeypatch.setenv("ROBOFARM_MEDIA_DIR", str(tmp_path / "here"))
    assert default_media_dir(None) == tmp_path / "here"


def test_closing_the_store_abandons_a_video_at_its_next_frame(
    finished: str, tmp_path: Path
) -> None:
    """A stopping server must not wait for a video nobody will see."""
    store = MediaStore(
        directory=tmp_path / "media", still=STILL, video=View(width=160, height=120, fps=120)
    )
    with TestClient(create_app(database_url=finished, media=store)) as client:
        robot_id = _best(client)["robot_id"]
        assert client.get(f"/runs/1/robots/{robot_id}/video.mp4").status_code == 202
        deadline = time.monotonic() + 60
        while client.get(f"/runs/1/robots/{robot_id}/video.mp4").json().get("frames_done", 0) < 1:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        started = time.monotonic()
    assert time.monotonic() - started < 2  # closed at the next frame, not after 120 more
    assert not list((tmp_path / "media").glob("*"))  # nothing half-written left behind
