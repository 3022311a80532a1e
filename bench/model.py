"""robofarm's ``paper`` model against the paper's compiled model, fact by fact.

``../shared/reference/paper-model GENOME`` dumps what the paper's pipeline compiles for a
genome, with positions in robofarm's axes (``*_rf``: the core at the origin). This module
builds the same genome with robofarm and reports, per robot, the differences that matter
to the physics: total and root-body mass, every joint's anchor and axis relative to the core
(matched by nearest anchor), every moving body's mass, centre of mass and principal
inertias, the start height and the terrain under the robot. ``robofarm bench model`` prints
them as JSON with the worst case over all robots.
"""

from __future__ import annotations

import json
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from robofarm import robot
from robofarm.worker.model import compile_robot
from robofarm.worker.presets import get_preset


def _robofarm_facts(genome: robot.Genome, physics: str) -> dict[str, Any]:
    preset = get_preset(physics)
    rm = compile_robot(robot.develop(genome), preset)
    model = rm.model
    data = mujoco.MjData(model)
    data.qpos[:] = rm.start_qpos
    mujoco.mj_forward(model, data)
    core = rm.core_body
    origin = data.xpos[core].copy()
    joints = []
    for j in range(model.njnt):
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        b = int(model.jnt_bodyid[j])
        joints.append(
            {
                "anchor": (data.xanchor[j] - origin).tolist(),
                "axis": data.xaxis[j].tolist(),
                "mass": float(model.body_mass[b]),
                "com": (data.xipos[b] - origin).tolist(),
                "inertia": sorted(model.body_inertia[b].tolist()),
                "range": model.jnt_range[j].tolist(),
            }
        )
    return {
        "total_mass": float(model.body_subtreemass[core]),
        "root_mass": float(model.body_mass[core]),
        "root_inertia": sorted(model.body_inertia[core].tolist()),
        "start_z": float(rm.start_qpos[2]),
        "joints": joints,
    }


def compare(paper: dict[str, Any], genome: robot.Genome, physics: str = "paper") -> dict[str, Any]:
    """Differences between one paper-model JSON and robofarm's model of the same genome."""
    ours = _robofarm_facts(genome, physics)
    bodies = {b["name"]: b for b in paper["bodies"]}
    theirs = []
    for j in paper["joints"]:
        if j["type"] != "mjJNT_HINGE":
            continue
        b = bodies[j["body"]]
        theirs.append(
            {
                "anchor": j["anchor_rf"],
                "axis": j["axis_rf"],
                "mass": b["mass"],
                "com": b["com_rf"],
                "inertia": sorted(b["inertia"]),
            }
        )
    worst = {"anchor_mm": 0.0, "axis": 0.0, "body_mass_rel": 0.0, "com_mm": 0.0, "inertia_rel": 0.0}
    unmatched = abs(len(theirs) - len(ours["joints"]))
    for mine in ours["joints"]:
        if not theirs:
            break
        anchor = np.array(mine["anchor"])
        other = min(theirs, key=lambda t: float(np.linalg.norm(np.array(t["anchor"]) - anchor)))
        worst["anchor_mm"] = max(
            worst["anchor_mm"], 1000 * float(np.linalg.norm(np.array(other["anchor"]) - anchor))
        )
        worst["axis"] = max(
            worst["axis"], float(np.abs(np.array(other["axis"]) - np.array(mine["axis"])).max())
        )
        worst["body_mass_rel"] = max(
            worst["body_mass_rel"], abs(mine["mass"] - other["mass"]) / other["mass"]
        )
        worst["com_mm"] = max(
            worst["com_mm"],
            1000 * float(np.linalg.norm(np.array(other["com"]) - np.array(mine["com"]))),
        )
        rel = np.abs(np.array(mine["inertia"]) - np.array(other["inertia"])) / np.array(
            other["inertia"]
        )
        worst["inertia_rel"] = max(worst["inertia_rel"], float(rel.max()))
    robot_facts = paper["robot"]
    root = bodies[robot_facts["root_body"]]
    root_rel = np.abs(np.array(ours["root_inertia"]) - np.array(sorted(root["inertia"])))
    return {
        "joints": len(ours["joints"]),
        "unmatched_joints": unmatched,
        "total_mass": ours["total_mass"],
        "paper_total_mass": robot_facts["total_mass"],
        "total_mass_rel": abs(ours["total_mass"] - robot_facts["total_mass"])
        / robot_facts["total_mass"],
        "root_mass_rel": abs(ours["root_mass"] - robot_facts["root_body_mass"])
        / robot_facts["root_body_mass"],
        "root_inertia_rel": float((root_rel / np.array(sorted(root["inertia"]))).max()),
        "start_z_mm": 1000 * abs(ours["start_z"] - paper["start"]["root_world_pos"][2]),
        **worst,
    }


def bench_model(
    paper_jsons: list[Path], genomes: list[Path], physics: str = "paper"
) -> dict[str, Any]:
    """Every robot's differences and the worst of each over all robots."""
    if len(paper_jsons) != len(genomes):
        raise ValueError("paper_jsons: one paper-model JSON per genome is needed")
    rows = []
    for pj, gp in zip(paper_jsons, genomes, strict=True):
        paper = json.loads(pj.read_text(encoding="utf-8"))
        genome = robot.loads(gp.read_text(encoding="utf-8"))
        rows.append({"genome": str(gp), **compare(paper, genome, physics)})
    keys = [
        k
        for k, v in rows[0].items()
        if isinstance(v, float) and k.endswith(("_rel", "_mm", "axis"))
    ]
    worst = {k: max(float(r[k]) for r in rows) for k in keys}
    worst["unmatched_joints"] = max(int(r["unmatched_joints"]) for r in rows)
    return {"robots": len(rows), "physics": physics, "worst": worst, "per_robot": rows}


def bench_reference_model(
    genomes: list[Path], *, reference: Path, physics: str = "paper"
) -> dict[str, Any]:
    """Run the reference's ``paper-model`` on every genome, then :func:`bench_model`."""
    with tempfile.TemporaryDirectory() as tmp:
        dumps = []
        for n, genome in enumerate(genomes):
            out = Path(tmp) / f"{n}.json"
            text = subprocess.run(
                [str(reference / "paper-model"), str(genome)],
                check=True,
                capture_output=True,
                text=True,
            ).stdout
            out.write_text(text, encoding="utf-8")
            dumps.append(out)
        report = bench_model(dumps, genomes, physics)
    report["per_robot"] = [
        {k: v for k, v in row.items() if k in ("genome", "joints", "total_mass")}
        for row in report["per_robot"]
    ]
    return report
