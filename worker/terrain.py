"""The rough corridor every robot walks: a fixed, seeded noise height map.

It follows the paper's code: a 100 x 100 grid over 20 m x 20 m, heights from 10-octave
gradient (Perlin) noise sampled every 0.6 noise units and scaled by 0.3 m, two grid lines
raised to 0.6 m as corridor walls about 6 m apart along the direction of travel (+x), the
last tenth of the track flat. The map is a pure function of its settings, computed once per
process and cached, so every evaluation of every robot sees the same ground.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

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
