"""``robofarm bench paper``: the ``paper`` preset against the paper's own code, on both grounds.

``../shared/reference/compare`` does this for the rough terrain; this benchmark adds the
flat strip (where a 30-s walk is far less chaotic, so ranks mean more) and reports, per
terrain: Spearman's rho of robofarm's displacement against the paper's and of its fitness
against the paper's fitness (both rules applied on both sides), the median ratio of
|displacement|, the share of robots each rule zeroes on each side, and CPU seconds per
evaluation (robofarm in this process, the paper's ``cpu_seconds`` of ``simulate_scenes``).
The paper's side runs ``paper-eval --json`` of the reference checkout, in its own venv.
"""

from __future__ import annotations

import json
import subprocess
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr

from robofarm import robot
from robofarm.worker.presets import get_preset
from robofarm.worker.simulation import simulator_for


def _robofarm(job: tuple[str, str, str, float | None]) -> dict[str, Any]:
    path, physics, terrain, duration = job
    genome = robot.loads(Path(path).read_text(encoding="utf-8"))
    preset = get_preset(physics).with_terrain(terrain)
    if duration is not None:
        preset = preset.with_duration(duration)
    body = robot.develop(genome)
    started = time.process_time()
    sim = simulator_for(body, preset)
    result = sim.evaluate(robot.parameters(genome))
    return {
        "fitness": result.fitness,
        "displacement": result.displacement,
        "zeroed_by": result.zeroed_by,
        "simulated": result.simulated,
        "cpu_seconds": time.process_time() - started,
        "hinges": body.hinge_count,
        "modules": body.size,
    }


def _paper(
    reference: Path, env: str, paths: list[str], duration: float | None
) -> list[dict[str, Any]]:
    extra = ["--duration", str(duration)] if duration is not None else []
    out = subprocess.run(
        [str(reference / "paper-eval"), "--json", "--env", env, *extra, *paths],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def _rho(a: list[float], b: list[float]) -> float | None:
    if len(a) < 3 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return None
    return round(float(spearmanr(a, b).statistic), 4)


def compare(
    genomes: list[Path],
    *,
    reference: Path,
    physics: str = "paper",
    terrains: tuple[str, ...] = ("flat", "rough"),
    jobs: int = 2,
    duration: float | None = None,
    replay: bool = False,
) -> dict[str, Any]:
    paths = [str(p) for p in genomes]
    report: dict[str, Any] = {"robots": len(paths), "physics": physics, "terrains": {}}
    for terrain in terrains:
        result = _terrain(paths, reference, physics, terrain, jobs, duration)
        if replay:
            result.update(_replay_figures(paths, reference, terrain, jobs, duration, result))
        report["terrains"][terrain] = result
    return report


def _replayed(job: tuple[str, str, str, float | None]) -> dict[str, Any]:
    from robofarm.bench.paperreplay import replay

    path, reference, env, duration = job
    return replay(Path(reference), Path(path), env=env, duration=duration or 30.0)


def _replay_figures(
    paths: list[str],
    reference: Path,
    terrain: str,
    jobs: int,
    duration: float | None,
    result: dict[str, Any],
) -> dict[str, Any]:
    """The version floor: the paper's own model in this MuJoCo against the paper's scores."""
    env = "flat" if terrain == "flat" else "rough"
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        replays = list(pool.map(_replayed, [(p, str(reference), env, duration) for p in paths]))
    rows = result["per_robot"]
    both = [
        (r, q)
        for r, q in zip(rows, replays, strict=True)
        if q["displacement"] is not None and r["paper_displacement"] is not None
    ]
    for r, q in zip(rows, replays, strict=True):
        r["replay_displacement"] = q["displacement"]
        r["replay_zeroed_by"] = q["zeroed_by"]
    return {
        "replay_rho_displacement_vs_paper": _rho(
            [r["paper_displacement"] for r, _ in both], [q["displacement"] for _, q in both]
        ),
        "robofarm_rho_displacement_vs_replay": _rho(
            [r["robofarm_displacement"] for r, _ in both], [q["displacement"] for _, q in both]
        ),
        "replay_outliers_percent": round(
            100.0 * sum(q["zeroed_by"] == "outliers" for _, q in both) / max(len(both), 1), 1
        ),
    }


def _terrain(
    paths: list[str],
    reference: Path,
    physics: str,
    terrain: str,
    jobs: int,
    duration: float | None,
) -> dict[str, Any]:
    env = "flat" if terrain == "flat" else "rough"
    chunks = [paths[i::jobs] for i in range(jobs)]
    with ThreadPoolExecutor(max_workers=jobs) as threads:
        papers = list(threads.map(lambda c: _paper(reference, env, c, duration), chunks))
    paper_rows: dict[str, dict[str, Any]] = {}
    for chunk, rows in zip(chunks, papers, strict=True):
        paper_rows.update(zip(chunk, rows, strict=True))
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        ours = list(pool.map(_robofarm, [(p, physics, terrain, duration) for p in paths]))
    rows = [
        {"genome": p, "paper": paper_rows[p], "robofarm": o}
        for p, o in zip(paths, ours, strict=True)
    ]
    sim = [r for r in rows if r["paper"]["displacement"] is not None and r["robofarm"]["simulated"]]
    ratios = [
        abs(r["robofarm"]["displacement"]) / abs(r["paper"]["displacement"])
        for r in sim
        if r["paper"]["displacement"] and r["robofarm"]["displacement"]
    ]

    def share(side: str, rule: str) -> float:
        if side == "paper":
            hit = [
                (r["paper"]["outliers"] or 0) > 1
                if rule == "outliers"
                else bool(r["paper"]["fell_off"]) and (r["paper"]["outliers"] or 0) <= 1
                for r in sim
            ]
        else:
            hit = [r["robofarm"]["zeroed_by"] == rule for r in sim]
        return round(100.0 * sum(bool(h) for h in hit) / max(len(sim), 1), 1)

    cpu_rf = [r["robofarm"]["cpu_seconds"] for r in sim]
    cpu_paper = [r["paper"]["cpu_seconds"] for r in sim]
    return {
        "simulated_robots": len(sim),
        "count_mismatches": sum(
            r["paper"]["modules"] != r["robofarm"]["modules"]
            or r["paper"]["hinges"] != r["robofarm"]["hinges"]
            for r in rows
        ),
        "rho_displacement": _rho(
            [r["paper"]["displacement"] for r in sim],
            [r["robofarm"]["displacement"] for r in sim],
        ),
        "rho_fitness": _rho(
            [r["paper"]["fitness"] for r in rows], [r["robofarm"]["fitness"] for r in rows]
        ),
        "median_abs_displacement_ratio": round(float(np.median(ratios)), 4) if ratios else None,
        "zeroed_percent": {
            "paper": {"outliers": share("paper", "outliers"), "fall": share("paper", "fall")},
            "robofarm": {
                "outliers": share("robofarm", "outliers"),
                "fall": share("robofarm", "fall"),
                "unstable": share("robofarm", "unstable"),
            },
        },
        "cpu_seconds_per_evaluation": {
            "robofarm": round(float(np.mean(cpu_rf)), 3) if cpu_rf else None,
            "paper": round(float(np.mean(cpu_paper)), 3) if cpu_paper else None,
            "ratio_median": round(float(np.median(np.array(cpu_rf) / np.array(cpu_paper))), 3)
            if cpu_rf
            else None,
        },
        "per_robot": [
            {
                "genome": r["genome"],
                "paper_displacement": r["paper"]["displacement"],
                "paper_fitness": r["paper"]["fitness"],
                "robofarm_displacement": r["robofarm"]["displacement"],
                "robofarm_fitness": r["robofarm"]["fitness"],
                "robofarm_zeroed_by": r["robofarm"]["zeroed_by"],
                "paper_outliers": r["paper"]["outliers"],
            }
            for r in rows
        ],
    }
