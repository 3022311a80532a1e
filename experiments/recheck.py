"""``robofarm recheck``: a run's best robots, with their learned controllers, run again.

A learner tunes its controller to the physics it is given, and cheap physics can be
exploited (a gait tuned under ``fast`` may stumble under ``paper``). So before reporting
winners, run each one again twice: under the run's own physics, which must give back the
recorded fitness exactly (the database and the simulator still agree), and under the
reference preset, whose ranking is the one to trust.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
from scipy.stats import spearmanr
from tqdm import tqdm

from robofarm import db, robot
from robofarm.worker.presets import PhysicsPreset, get_preset
from robofarm.worker.simulation import evaluate_genome
from robofarm.worker.stack import UNKNOWN, Stack, current, current_fingerprint, differences_of


@dataclass(frozen=True, slots=True)
class Recheck:
    """One robot: its recorded fitness, the same trial again, and the reference trial."""

    rank: int
    robot_id: int
    generation: int
    recorded: float
    again: float
    reference: float
    reference_rank: int

    @property
    def reproduced(self) -> bool:
        return self.again == self.recorded


def recheck(
    sessions: db.SessionFactory,
    run_id: int,
    *,
    top: int = 10,
    preset: str = "paper",
    progress: bool = True,
) -> dict[str, object]:
    """The run's ``top`` robots under its own physics and under ``preset``, best first.

    Raises ``db.NotFoundError`` for an unknown run and ``ValueError`` naming the argument
    for a bad ``top`` or ``preset``.
    """
    if top < 1:
        raise ValueError(f"--top: must be at least 1, got {top}")
    reference = get_preset(preset)
    with sessions() as session:
        run = db.get_run(session, run_id)
        if run is None:
            raise db.NotFoundError(f"run {run_id}: no such run")
        best = db.best_robots(session, run_id, limit=top)
    if not best:
        raise ValueError(f"run {run_id}: no evaluated robot yet")
    physics_note = _physics_note(run)
    duration = float(run.config["duration"])
    terrain = str(run.config.get("terrain", "rough"))
    own = get_preset(str(run.config["physics"])).with_duration(duration).with_terrain(terrain)
    reference = reference.with_duration(duration).with_terrain(terrain)
    bar = tqdm(
        total=2 * len(best), desc=f"run {run_id}", unit="sim", disable=not progress, leave=False
    )
    rows: list[tuple[db.RobotRow, float, float]] = []
    try:
        for row in best:
            genome = robot.loads(row.genome)
            if row.learned_params is not None:
                genome = robot.with_parameters(genome, list(row.learned_params))
            again = _trial(genome, own, bar.update)
            rows.append((row, again, _trial(genome, reference, bar.update)))
    finally:
        bar.close()
    order = np.argsort([-r[2] for r in rows], kind="stable")
    reference_rank = np.empty(len(rows), dtype=int)
    reference_rank[order] = np.arange(1, len(rows) + 1)
    checks = [
        Recheck(
            rank=i + 1,
            robot_id=row.robot_id,
            generation=row.generation,
            recorded=float(row.fitness or 0.0),
            again=again,
            reference=ref,
            reference_rank=int(reference_rank[i]),
        )
        for i, (row, again, ref) in enumerate(rows)
    ]
    rho = None
    if len(checks) >= 3:
        pairs = ([c.recorded for c in checks], [c.reference for c in checks])
        rho = float(spearmanr(*pairs).statistic)
    ratios = [c.reference / c.recorded for c in checks if c.recorded != 0.0]
    return {
        "run": run_id,
        "physics": own.name,
        "reference": reference.name,
        "duration_s": duration,
        "robots": [{**asdict(c), "reproduced": c.reproduced} for c in checks],
        "all_reproduced": all(c.reproduced for c in checks),
        "run_physics": run.fingerprint or UNKNOWN,
        "this_physics": current_fingerprint(),
        "other_physics": physics_note,
        "spearman_recorded_vs_reference": None if rho is None else round(rho, 4),
        "median_ratio_reference_to_recorded": round(float(np.median(ratios)), 4)
        if ratios
        else None,
    }


def _physics_note(run: db.RunRow) -> str | None:
    """None when the run was recorded under this machine's physics; else what differs
    (or that its stack is unknown): then a difference is other physics, not a failure."""
    if run.stack is None or run.fingerprint is None:
        return (
            "the run's stack is unknown (recorded before robofarm stored stacks); "
            "a difference may be other physics"
        )
    here = current(native_filter=False)
    if here.fingerprint == run.fingerprint:
        return None
    changed = ", ".join(differences_of(Stack.from_dict(run.stack), here))
    return (
        f"recorded under physics {run.fingerprint}, this machine's is {here.fingerprint} "
        f"(run -> here: {changed})"
    )


def _trial(genome: robot.Genome, preset: PhysicsPreset, tick: Callable[[int], object]) -> float:
    fitness = evaluate_genome(genome, preset).fitness
    tick(1)
    return fitness


def recheck_text(report: dict[str, object]) -> str:
    robots = report["robots"]
    if not isinstance(robots, list):
        raise TypeError("report: robots must be a list")
    lines = [
        f"run {report['run']}: its best {len(robots)} robots with their learned controllers, "
        f"{report['duration_s']:g}-s trials",
        f"{'rank':>4}  {'robot':>6}  {'born':>5}  {'recorded':>9}  "
        f"{str(report['physics']) + ' again':>11}  {report['reference']:>9}  ref rank",
    ]
    for r in robots:
        mark = "" if r["reproduced"] else "  (differs!)"
        lines.append(
            f"{r['rank']:>4}  {r['robot_id']:>6}  {r['generation']:>5}  {r['recorded']:>9.4f}  "
            f"{r['again']:>11.4f}  {r['reference']:>9.4f}  {r['reference_rank']:>8}{mark}"
        )
    other = report.get("other_physics")
    if report["all_reproduced"]:
        lines.append("recorded fitness reproduced: yes, every robot")
    elif other and "unknown" not in str(other):
        lines.append(f"recorded fitness reproduced: other physics, not expected to: {other}")
    elif other:
        lines.append(f"recorded fitness reproduced: NO, but {other}")
    else:
        lines.append("recorded fitness reproduced: NO: the simulator has changed")
    rho = report["spearman_recorded_vs_reference"]
    if rho is not None:
        lines.append(f"rank correlation, recorded vs {report['reference']}: {rho:.3f}")
    ratio = report.get("median_ratio_reference_to_recorded")
    if ratio is not None:
        lines.append(f"median fitness ratio, {report['reference']} / recorded: {ratio:.3f}")
    return "\n".join(lines)
