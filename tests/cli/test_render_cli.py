"""``robofarm render`` and ``robofarm view`` as users meet them: files written, the
video's fitness equal to ``evaluate``'s and to a stored robot's, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import imageio.v3 as iio
import pytest

from robofarm import db, robot
from robofarm.robot import Brick, Core, Genome, Hinge
from tests.conftest import TINY, run_cli

GENOME = Genome(core=Core(front=Hinge(front=Brick()), sides=Hinge(front=Brick())))
SMALL = ("--size", "160x120", "--fps", "10")


@pytest.fixture
def genome_file(tmp_path: Path) -> Path:
    path = tmp_path / "robot.json"
    path.write_text(robot.dumps(GENOME))
    return path


@pytest.mark.parametrize("preset", ["fast", "paper"])
def test_the_fitness_printed_with_a_video_is_evaluates(
    tmp_path: Path, genome_file: Path, preset: str
) -> None:
    trial = ("--preset", preset, "--duration", "1", "--params", "[0.9, 0.1, 0.7, 0.6]")
    video = tmp_path / "gait.mp4"
    out = run_cli("render", str(genome_file), *trial, *SMALL, "--video", str(video), "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    evaluated = json.loads(run_cli("evaluate", str(genome_file), *trial, "--json").stdout)
    assert report["fitness"] == evaluated["fitness"] and report["fitness"] != 0.0
    assert report["displacement"] == evaluated["displacement"]
    assert report["frames"] == 11 and iio.imread(video).shape == (11, 120, 160, 3)
    assert "still" not in report and not (tmp_path / "robot.png").exists()
    again = ("--video", str(video), "--force")
    text = run_cli("render", str(genome_file), *trial, *SMALL, *again)
    assert f"fitness: {evaluated['fitness']:.4f} m" in text.stdout.splitlines()[-1]


def test_a_still_by_default_in_the_working_directory(tmp_path: Path, genome_file: Path) -> None:
    import subprocess

    from tests.conftest import robofarm_command

    out = subprocess.run(
        [*robofarm_command(), "render", str(genome_file), "--size", "160x120", "--camera", "top"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert iio.imread(tmp_path / "robot.png").shape == (120, 160, 3)
    assert "wrote robot.png (160x120" in out.stdout


def test_a_stored_robot_renders_with_its_runs_physics_and_learned_controller(
    tmp_path: Path,
) -> None:
    url = f"sqlite:///{tmp_path / 'r.sqlite'}"
    sets = [f"--set={k}={'null' if v is None else v}" for k, v in TINY.items()]
    made = run_cli("run", "--local", "--json", "--seed", "5", "--db", url, *sets)
    assert made.returncode == 0, made.stderr
    engine = db.make_engine(url)
    with db.session_factory(engine)() as session:
        best = db.best_robots(session, 1, limit=1)[0]
    engine.dispose()
    assert best.learned_params is not None
    video = tmp_path / "best.mp4"
    args = ("render", "--run", "1", "--robot", str(best.robot_id), "--db", url, *SMALL)
    out = run_cli(*args, "--video", str(video), "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["fitness"] == best.fitness == report["recorded_fitness"]
    assert report["preset"] == TINY["physics"] and report["duration_s"] == TINY["duration"]
    assert report["frames"] == 11
    missing = run_cli("render", "--run", "1", "--robot", "999", "--db", url)
    assert missing.returncode == 2 and "--robot: run 1 has no robot 999" in missing.stderr
    mixed = run_cli(*args, "--preset", "paper")
    assert mixed.returncode == 2 and "--preset:" in mixed.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--size", "640"), "argument --size: must be WIDTHxHEIGHT"),
        (("--size", "641x480"), "argument --size: must be WIDTHxHEIGHT"),
        (("--fps", "500"), "argument --fps: must lie in [1, 120]"),
        (("--fps", "x"), "argument --fps:"),
        (("--camera", "front"), "argument --camera: invalid choice"),
        (("--run", "1"), "--run, --robot: give both"),
    ],
)
def test_bad_render_flags_exit_2_naming_the_flag(
    genome_file: Path, args: tuple[str, ...], message: str
) -> None:
    out = run_cli("render", str(genome_file), *args)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], out.stderr


def test_no_gl_is_one_line_naming_mujoco_gl_and_exit_2(tmp_path: Path, genome_file: Path) -> None:
    out = run_cli(
        "render", str(genome_file), "--out", str(tmp_path / "x.png"), env={"MUJOCO_GL": "bogus"}
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "MUJOCO_GL" in lines[0] and "Traceback" not in out.stderr
    assert not (tmp_path / "x.png").exists()
    # everything else still works with that setting
    assert (
        run_cli(
            "evaluate", str(genome_file), "--duration", "1", env={"MUJOCO_GL": "bogus"}
        ).returncode
        == 0
    )


def test_view_without_a_display_is_one_line(genome_file: Path) -> None:
    out = run_cli("view", str(genome_file), env={"DISPLAY": "", "WAYLAND_DISPLAY": ""})
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "needs a display" in lines[0] and "--video" in lines[0]


def test_view_drives_the_viewer_with_the_evaluating_simulator(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Without a display here, MuJoCo's viewer is replaced by one that records its syncs:
    a whole trial runs (its fitness is evaluate's), then the window 'closes' mid-trial."""
    import mujoco.viewer

    from robofarm.cli import viewer as view_module
    from robofarm.worker.presets import FAST
    from robofarm.worker.simulation import evaluate_genome

    preset = FAST.with_duration(0.5)
    frames = len(range(round(0.5 * view_module.FPS) + 1))

    class Viewer:
        def __init__(self) -> None:
            self.syncs: list[float] = []

        def __enter__(self) -> Viewer:
            return self

        def __exit__(self, *exc: object) -> None:
            pass

        def is_running(self) -> bool:
            return len(self.syncs) < frames + 5  # closed early in the second trial

        def sync(self) -> None:
            self.syncs.append(self.data.time)

    fake = Viewer()

    def launch(model: object, data: object) -> Viewer:
        fake.data = data  # type: ignore[attr-defined]
        return fake

    monkeypatch.setattr(view_module, "has_display", lambda: True)
    monkeypatch.setattr(mujoco.viewer, "launch_passive", launch)
    params = (0.9, 0.1, 0.7, 0.6)
    trials = view_module.view_command(GENOME, params=params, preset=preset)
    assert (
        len(trials) == 1
        and trials[0].fitness == evaluate_genome(GENOME, preset, params=params).fitness
    )
    assert len(fake.syncs) == frames + 5
    assert fake.syncs[:frames] == sorted(fake.syncs[:frames]) and fake.syncs[frames] == 0.0
