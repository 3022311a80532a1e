"""The ground every robot walks: the paper's own height fields, and robofarm's first one.

``paper_terrain("rough")`` is the paper's ``thin_crater((10, 10), 0.3, 0, 0.1)``
(``ci_group/terrains.py:134-197``) and ``paper_terrain("flat")`` its ``flat_thin()``
(``:34-53``), placed as the paper's scene places them. The paper hands pyrr's (x, y, z, w)
identity quaternion to MuJoCo, which reads (w, x, y, z): its terrain and its robot are both
turned 180 degrees about z. robofarm keeps its robot unturned, facing +x, so it turns the
ground instead: robofarm's x is the paper's world +y (the axis of its fitness) and robofarm's
y the paper's -x. Under that map every height-field point lands where the paper has it, and
the robot starts where the paper's does, at the origin, over the flat tenth of the track.
The heights are the paper's values, written into the compiled model as the paper writes them
(raw, so negative heights stay; ``MjSpec`` would normalise them to [0, 1]).

``make_terrain`` is robofarm's first corridor (its own seeded noise, the flat part at the
far end, the start at x = -9), kept for the ``paper-v1`` and ``fast-v1`` physics.
Each map is a pure function of its settings, computed once per process and cached.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from robofarm.worker.perlin import pnoise2

# The kinds are named in presets, which a run's config and the command line read without
# numpy; re-exported here, where the grounds are built.
from robofarm.worker.presets import TERRAINS, TerrainKind

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True, kw_only=True)
class TerrainSettings:
    size: float = 20.0
    grid: int = 100
    octaves: int = 10
    noise_step: float = 0.6
    height_scale: float = 0.3
    wall_height: float = 0.6
    wall_separation: float = 6.0
    flat_fraction: float = 0.1
    seed: int = 0
    start_x: float = -9.0

    def __post_init__(self) -> None:
        if self.size <= 0:
            raise ValueError(f"size: must be > 0, got {self.size}")
        if self.grid < 4:
            raise ValueError(f"grid: must be at least 4, got {self.grid}")
        if self.octaves < 1:
            raise ValueError(f"octaves: must be at least 1, got {self.octaves}")
        if not 0.0 <= self.flat_fraction < 1.0:
            raise ValueError(f"flat_fraction: must lie in [0, 1), got {self.flat_fraction}")
        if not -self.size / 2 < self.start_x < self.size / 2:
            raise ValueError(f"start_x: must lie inside the terrain, got {self.start_x}")


@dataclass(frozen=True, slots=True)
class Terrain:
    """Heights in metres on the grid, rows along y and columns along x (MuJoCo's layout)."""

    settings: TerrainSettings
    heights: FloatArray

    @property
    def top(self) -> float:
        return float(self.heights.max())

    def normalized(self) -> FloatArray:
        """The height field as MuJoCo stores it: elevation / top, in [0, 1]."""
        top = self.top
        return self.heights / top if top > 0 else np.zeros_like(self.heights)

    def max_height_in(self, x0: float, x1: float, y0: float, y1: float) -> float:
        """Highest grid point under a rectangle, for dropping a robot safely above it."""
        s = self.settings
        step = s.size / (s.grid - 1)
        half = s.size / 2

        def index(v: float) -> int:
            return int(np.clip(round((v + half) / step), 0, s.grid - 1))

        c0, c1 = index(x0) - 1, index(x1) + 1
        r0, r1 = index(y0) - 1, index(y1) + 1
        block = self.heights[max(r0, 0) : r1 + 1, max(c0, 0) : c1 + 1]
        return float(block.max())


def _fade(t: FloatArray) -> FloatArray:
    return t * t * t * (t * (t * 6 - 15) + 10)


def perlin(x: FloatArray, y: FloatArray, gradients: FloatArray) -> FloatArray:
    """Classic 2-D gradient noise on a periodic lattice of unit gradient vectors."""
    period = gradients.shape[0]
    xi, yi = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    xf, yf = x - xi, y - yi

    def corner(dx: int, dy: int) -> FloatArray:
        g = gradients[(xi + dx) % period, (yi + dy) % period]
        dot: FloatArray = g[..., 0] * (xf - dx) + g[..., 1] * (yf - dy)
        return dot

    u, v = _fade(xf), _fade(yf)
    bottom = corner(0, 0) + u * (corner(1, 0) - corner(0, 0))
    top = corner(0, 1) + u * (corner(1, 1) - corner(0, 1))
    out: FloatArray = bottom + v * (top - bottom)
    return out


@lru_cache(maxsize=4)
def make_terrain(settings: TerrainSettings = TerrainSettings()) -> Terrain:
    rng = np.random.default_rng(settings.seed)
    angles = rng.uniform(0.0, 2 * np.pi, size=(256, 256))
    gradients = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    n = settings.grid
    cols, rows = np.meshgrid(np.arange(n), np.arange(n))
    # A seeded sub-lattice offset: gradient noise is exactly 0 at integer lattice points,
    # and 0.6-unit sampling would hit them every fifth sample in every octave.
    offset_x, offset_y = rng.uniform(0.0, 1.0, size=2)
    x = cols * settings.noise_step + offset_x
    y = rows * settings.noise_step + offset_y
    noise = np.zeros((n, n))
    amplitude, frequency = 1.0, 1.0
    for _ in range(settings.octaves):
        noise += amplitude * perlin(x * frequency, y * frequency, gradients)
        amplitude *= 0.5
        frequency *= 2.0
    heights = settings.height_scale * noise
    flat_from = round(n * (1.0 - settings.flat_fraction))
    heights[:, flat_from:] = 0.0
    heights -= heights.min()
    step = settings.size / (n - 1)
    for y_wall in (-settings.wall_separation / 2, settings.wall_separation / 2):
        row = round((y_wall + settings.size / 2) / step)
        heights[row, :] = settings.wall_height
    heights.setflags(write=False)
    return Terrain(settings=settings, heights=heights)


@dataclass(frozen=True, slots=True)
class HeightField:
    """A height field as MuJoCo holds it, and where its geom sits in robofarm's frame.

    ``elevation`` is ``hfield_data`` (rows along the field's local y, columns along its
    local x); a point's height in metres is ``elevation * scale``. ``yaw`` turns the geom
    about z. ``start_ground`` is the height under the robot's start (the origin).
    """

    name: str
    elevation: FloatArray
    half_x: float
    half_y: float
    scale: float
    base: float
    pos: tuple[float, float]
    yaw: float

    @property
    def heights(self) -> FloatArray:
        out: FloatArray = self.elevation * self.scale
        return out

    @property
    def size(self) -> tuple[float, float, float, float]:
        return (self.half_x, self.half_y, self.scale, self.base)

    @property
    def quat(self) -> tuple[float, float, float, float]:
        return (math.cos(self.yaw / 2), 0.0, 0.0, math.sin(self.yaw / 2))


def _thin_crater_heights(half: float, ruggedness: float, granularity: float) -> FloatArray:
    """The paper's ``thin_crater`` heightmap, indexed [i][j] as its code builds it."""
    n = int(100 * half * granularity)
    i, j = np.meshgrid(
        np.arange(n, dtype=np.float64), np.arange(n, dtype=np.float64), indexing="ij"
    )
    # rugged_heightmap: pnoise2(x / edges * C1 * size * density, y / ..., 10 octaves) where
    # np.fromfunction hands its lambda (y, x) = (i, j): the same float64 arithmetic, in order.
    rugged = pnoise2(j / n * 4.0 * half * 1.5, i / n * 4.0 * half * 1.5, 10)
    heights: FloatArray = (ruggedness * rugged + 0.0) / (ruggedness + 0.0)
    heights[:, j[0] > n * 0.9] = 0.0  # the flat tenth: index j > 90
    wanted = 3.0  # the corridor's width between the walls
    for wall in (n / 2 - (wanted / 2) / half * n, n / 2 + (wanted / 2) / half * n):
        heights[i[:, 0] == wall, :] = 2.0
    return heights


@lru_cache(maxsize=4)
def paper_terrain(kind: TerrainKind = "rough") -> HeightField:
    """The paper's rough corridor or its flat strip, in robofarm's frame."""
    if kind == "rough":
        heights = _thin_crater_heights(10.0, 0.3, 0.1)
        # _set_heightmap_values: hfield_data[y * len(heights) + x] = heights[x][y]
        elevation = np.ascontiguousarray(heights.T.astype(np.float32).astype(np.float64))
        # The geom sits at the paper's (0, size_y - 1) = (0, 9) turned 180 degrees; in
        # robofarm's frame that is (9, 0), turned +90 degrees.
        field = HeightField("rough", elevation, 10.0, 10.0, 0.3, 0.1, (9.0, 0.0), math.pi / 2)
    elif kind == "flat":
        elevation = np.zeros((10, 10))
        field = HeightField("flat", elevation, 3.0, 20.0, 1.0, 0.1, (19.0, 0.0), math.pi / 2)
    else:
        raise ValueError(f"terrain: must be one of {', '.join(TERRAINS)}, got {kind!r}")
    field.elevation.setflags(write=False)
    return field
