"""``bench render`` at toy size: the report's figures are the ones it measured."""

from __future__ import annotations

import pytest

from robofarm.bench.render import bench_render


def test_the_render_report_adds_up() -> None:
    report = bench_render(repeats=2, video_seconds=0.5, size=(64, 48))
    assert report["size"] == "64x48" and report["video_frames"] == 16  # 0.5 s at 30 fps
    stills = report["still_seconds_all"]
    assert isinstance(stills, list) and len(stills) == 2 and all(s > 0 for s in stills)
    wall, per = report["video_wall_seconds"], report["video_seconds_per_trial_second"]
    assert isinstance(wall, float) and isinstance(per, float)
    assert per == pytest.approx(wall / 0.5, rel=0.01)
    share = report["simulation_share"]
    assert isinstance(share, float) and 0 < share < 1
    assert report["fitness_equal"] is True
    first, cached = report["api_still_first_seconds"], report["api_still_cached_seconds"]
    assert isinstance(first, float) and isinstance(cached, float) and cached < first


def test_bad_arguments_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"^repeats:"):
        bench_render(repeats=0)
    with pytest.raises(ValueError, match=r"^video_seconds:"):
        bench_render(video_seconds=0)
