"""The native height-field filter: it must change the time of a step and nothing else."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robofarm.bench.fidelity import sample_robots
from robofarm.robot import develop
from robofarm.worker import collision
from robofarm.worker.presets import FAST, FAST_V1, PAPER, PAPER_V1, PhysicsPreset
from robofarm.worker.simulation import Simulator, simulator_for
from robofarm.worker.terrain import TerrainSettings, make_terrain


@pytest.fixture(autouse=True)
def _filter_in_place() -> Iterator[None]:
    """Whatever a test switches, the process keeps the filter installed afterwards."""
    yield
    collision.install()


def test_the_filter_is_built_and_active_here() -> None:
    status = collision.install()
    assert status == collision.FilterStatus(True, "active")
    assert collision.library_path().exists()


def _trajectory(sim: Simulator, params: tuple[float, ...]) -> np.ndarray:
    return sim.trajectory(params)


@pytest.mark.parametrize(
    ("preset", "seed"),
    [
        (FAST.with_duration(4.0), 0),
        (FAST.with_duration(4.0), 3),
        (PAPER.with_duration(2.0), 5),
        (FAST.with_duration(3.0).with_terrain("flat"), 1),
        (FAST_V1.with_duration(4.0), 0),
        (PAPER_V1.with_duration(2.0), 5),
    ],
)
def test_trajectories_are_bit_for_bit_those_of_stock_mujoco(
    preset: PhysicsPreset, seed: int
) -> None:
    genome, params = sample_robots(1, seed)[0]
    sim = simulator_for(develop(genome), preset)  # compiling installs the filter
    assert collision.status().active
    filtered = _trajectory(sim, params)
    collision.uninstall()
    assert not collision.status().active
    stock = _trajectory(sim, params)
    assert filtered.shape == stock.shape
    assert filtered[:, -1].max() > 0, "the robot never touched the ground: nothing was tested"
    assert np.array_equal(filtered, stock)


# The terrain as robofarm places it, and moved and tilted: the filter works in the field's frame.
_PLACEMENTS = {
    "level": ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]),
    "tilted": ([0.3, -0.2, 0.1], [0.98, 0.1, 0.15, 0.05]),
}


def _box_on_terrain(placement: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    terrain = make_terrain(TerrainSettings())
    ts = terrain.settings
    spec = mujoco.MjSpec()
    spec.add_hfield(
        name="t",
        size=[ts.size / 2, ts.size / 2, terrain.top, 0.5],
        nrow=ts.grid,
        ncol=ts.grid,
        userdata=terrain.normalized().ravel().tolist(),
    )
    pos, quat = _PLACEMENTS[placement]
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="t", pos=pos, quat=quat)
    body = spec.worldbody.add_body(name="box")
    body.add_freejoint()
    body.add_geom(name="box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.03, 0.03, 0.03])
    model = spec.compile()
    return model, mujoco.MjData(model)


_MODELS = {name: _box_on_terrain(name) for name in _PLACEMENTS}
_HEIGHTS = make_terrain(TerrainSettings()).heights


def _contacts(model: mujoco.MjModel, data: mujoco.MjData) -> list[tuple[float, ...]]:
    mujoco.mj_forward(model, data)
    return [(c.dist, *c.pos, *c.frame, c.geom[0], c.geom[1]) for c in data.contact[: data.ncon]]


@settings(max_examples=300, deadline=None)
@given(
    placement=st.sampled_from(sorted(_PLACEMENTS)),
    x=st.floats(-9.9, 9.9),
    y=st.floats(-9.9, 9.9),
    lift=st.floats(-0.05, 0.12),
    half=st.tuples(st.floats(0.002, 0.06), st.floats(0.002, 0.06), st.floats(0.002, 0.06)),
    quat=st.tuples(*(st.floats(-1.0, 1.0) for _ in range(4))).filter(
        lambda q: sum(v * v for v in q) > 1e-3
    ),
)
def test_any_box_pose_gets_exactly_mujocos_contacts(
    placement: str,
    x: float,
    y: float,
    lift: float,
    half: tuple[float, float, float],
    quat: tuple[float, float, float, float],
) -> None:
    """Boxes of any size and orientation, from under the surface to clear above it."""
    model, data = _MODELS[placement]
    model.geom_size[1] = half
    model.geom_rbound[1] = float(np.linalg.norm(half))
    step = 20.0 / 99
    row, col = round((y + 10) / step), round((x + 10) / step)
    # A point (x, y) above the field's grid, lifted off its surface, in world coordinates.
    local = np.array([x, y, _HEIGHTS[row, col] + lift])
    mujoco.mj_kinematics(model, data)
    data.qpos[:3] = data.geom_xpos[0] + data.geom_xmat[0].reshape(3, 3) @ local
    data.qpos[3:] = np.asarray(quat) / np.linalg.norm(quat)
    collision.install()
    filtered = _contacts(model, data)
    collision.uninstall()
    stock = _contacts(model, data)
    assert filtered == stock


def _child(env: dict[str, str]) -> dict[str, object]:
    """A fresh process: the filter's state is per process, the fallback must be too."""
    script = (
        "import json, warnings\n"
        "from robofarm.robot import random_genome, parameters\n"
        "from robofarm.worker import collision, evaluate_genome, FAST\n"
        "import numpy as np\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    g = random_genome(np.random.default_rng(4))\n"
        "    e = evaluate_genome(g, FAST.with_duration(2.0))\n"
        "s = collision.status()\n"
        "print(json.dumps({'active': s.active, 'reason': s.reason, 'fitness': e.fitness,\n"
        "                  'warnings': [str(w.message) for w in caught]}))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    result: dict[str, object] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def test_without_a_compiler_the_results_are_the_same_and_a_warning_says_why(
    tmp_path: Path,
) -> None:
    built = _child({collision.ENV_CACHE: str(tmp_path / "ok")})
    assert built["active"] is True and built["warnings"] == []
    missing = _child(
        {collision.ENV_CACHE: str(tmp_path / "none"), "CC": "", "PATH": "/nonexistent"}
    )
    assert missing["active"] is False
    assert "no C compiler" in str(missing["reason"])
    assert any("the same results" in str(w) for w in missing["warnings"])  # type: ignore[attr-defined]
    assert missing["fitness"] == built["fitness"]
    off = _child({collision.ENV_SWITCH: "0"})
    assert off["active"] is False and "switched off" in str(off["reason"])
    assert off["fitness"] == built["fitness"]
