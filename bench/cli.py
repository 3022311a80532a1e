"""How long a read command takes from the shell: ``robofarm runs`` on a database of runs,
``robofarm --help``, and a bare Python start for scale.

A person types ``robofarm runs`` to see where things stand; it should answer at once
(goal: under 0.5 s on an idle machine), which holds only while a read command imports
what it reads: the database layer, not the dispatcher, the learner, MuJoCo or Alembic.
Each command runs in a fresh interpreter, as from a shell; the report gives the median
and the fastest of the repeats, and which heavy packages the listing loaded.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["GOAL_SECONDS", "bench_cli"]

GOAL_SECONDS = 0.5
"""``robofarm runs``' median wall time this benchmark holds the listing to."""

HEAVY = (
    "mujoco",
    "ray",
    "skopt",
    "sklearn",
    "scipy",
    "alembic",
    "pydantic",
    "zss",
    "tqdm",
    "sqlalchemy.orm",
)
"""Packages a listing has no use for; the report names those it loaded anyway."""


def _timed(argv: list[str], repeats: int) -> dict[str, float]:
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(argv, check=True, capture_output=True)
        walls.append(time.perf_counter() - start)
    return {"median_s": round(statistics.median(walls), 4), "min_s": round(min(walls), 4)}


def _database(directory: Path, runs: int) -> str:
    """A SQLite database with ``runs`` queued runs of the quick preset."""
    from robofarm import db
    from robofarm.coordinator.config import build_config

    url = f"sqlite:///{directory / 'bench.sqlite'}"
    engine = db.make_engine(url)
    db.migrate(engine)
    config = build_config(preset="quick", overrides={}).model_dump(mode="json")
    with db.session_factory(engine)() as session:
        for seed in range(runs):
            db.create_run(session, config=config, seed=seed, name=f"run {seed}")
        session.commit()
    engine.dispose()
    return url


def _loaded(url: str) -> list[str]:
    """The heavy packages ``robofarm runs`` imports, read from the interpreter it ran in."""
    code = (
        "import sys, contextlib, io\n"
        "from robofarm.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        f"    main(['runs', '--db', {url!r}])\n"
        f"print(' '.join(p for p in {HEAVY!r} if p in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return out.stdout.split()


def bench_cli(*, repeats: int = 5, runs: int = 50) -> dict[str, object]:
    """Median and fastest wall time of ``robofarm runs`` (``runs`` runs listed), ``robofarm
    --help`` and ``python -c pass``, each ``repeats`` times in a fresh interpreter."""
    with tempfile.TemporaryDirectory(prefix="robofarm-bench-cli-") as directory:
        url = _database(Path(directory), runs)
        robofarm = [sys.executable, "-m", "robofarm"]
        listing = _timed([*robofarm, "runs", "--db", url], repeats)
        report: dict[str, object] = {
            "runs_listed": runs,
            "repeats": repeats,
            "robofarm_runs": listing,
            "robofarm_help": _timed([*robofarm, "--help"], repeats),
            "python_start": _timed([sys.executable, "-c", "pass"], repeats),
            "runs_loaded_heavy": _loaded(url),
            "goal_runs_under_s": {
                "goal": GOAL_SECONDS,
                "median_s": listing["median_s"],
                "met": listing["median_s"] < GOAL_SECONDS,
            },
        }
    return report
