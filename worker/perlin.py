"""Octave Perlin noise exactly as the ``noise`` package's ``pnoise2`` computes it.

The paper's rough terrain is ``noise.pnoise2`` sampled on a grid (``ci_group/terrains.py``).
That package (1.2.2, 2015) has no wheels and needs a C compiler, so this module computes the
same function with numpy: Ken Perlin's improved noise with his permutation table, the
package's 2-D gradient set (the first two components of its ``GRAD3`` table), fade
``6t^5 - 15t^4 + 10t^3``, octaves summed with persistence and lacunarity and divided by the
sum of the octaves' amplitudes. Every step runs in float32, as the package's C code does, so
the values agree bit for bit (checked against ``noise.pnoise2`` on the paper's whole grid and
on random points; ``tests/worker/test_terrain.py`` holds known values).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
F32 = npt.NDArray[np.float32]

_PERMUTATION = (
    151, 160, 137, 91, 90, 15, 131, 13, 201, 95, 96, 53, 194, 233, 7, 225, 140, 36, 103, 30,
    69, 142, 8, 99, 37, 240, 21, 10, 23, 190, 6, 148, 247, 120, 234, 75, 0, 26, 197, 62, 94,
    252, 219, 203, 117, 35, 11, 32, 57, 177, 33, 88, 237, 149, 56, 87, 174, 20, 125, 136, 171,
    168, 68, 175, 74, 165, 71, 134, 139, 48, 27, 166, 77, 146, 158, 231, 83, 111, 229, 122, 60,
    211, 133, 230, 220, 105, 92, 41, 55, 46, 245, 40, 244, 102, 143, 54, 65, 25, 63, 161, 1,
    216, 80, 73, 209, 76, 132, 187, 208, 89, 18, 169, 200, 196, 135, 130, 116, 188, 159, 86,
    164, 100, 109, 198, 173, 186, 3, 64, 52, 217, 226, 250, 124, 123, 5, 202, 38, 147, 118, 126,
    255, 82, 85, 212, 207, 206, 59, 227, 47, 16, 58, 17, 182, 189, 28, 42, 223, 183, 170, 213,
    119, 248, 152, 2, 44, 154, 163, 70, 221, 153, 101, 155, 167, 43, 172, 9, 129, 22, 39, 253,
    19, 98, 108, 110, 79, 113, 224, 232, 178, 185, 112, 104, 218, 246, 97, 228, 251, 34, 242,
    193, 238, 210, 144, 12, 191, 179, 162, 241, 81, 51, 145, 235, 249, 14, 239, 107, 49, 192,
    214, 31, 181, 199, 106, 157, 184, 84, 204, 176, 115, 121, 50, 45, 127, 4, 150, 254, 138,
    236, 205, 93, 222, 114, 67, 29, 24, 72, 243, 141, 128, 195, 78, 66, 215, 61, 156, 180,
)  # fmt: skip
_PERM = np.array(_PERMUTATION * 2, dtype=np.int64)
_GRADIENTS = np.array(
    [
        (1, 1), (-1, 1), (1, -1), (-1, -1), (1, 0), (-1, 0), (1, 0), (-1, 0),
        (0, 1), (0, -1), (0, 1), (0, -1), (1, 0), (-1, 0), (0, -1), (0, 1),
    ],
    dtype=np.float32,
)  # fmt: skip
_F = np.float32


def _grad(hash_: npt.NDArray[np.int64], x: F32, y: F32) -> F32:
    g = _GRADIENTS[hash_ & 15]
    out: F32 = x * g[..., 0] + y * g[..., 1]
    return out


def _fade(t: F32) -> F32:
    out: F32 = (t * t * t * (t * (t * _F(6) - _F(15)) + _F(10))).astype(np.float32)
    return out


def _noise2(x: F32, y: F32, repeat: np.float32) -> F32:
    i = np.floor(np.fmod(x, repeat)).astype(np.int64)
    j = np.floor(np.fmod(y, repeat)).astype(np.int64)
    ii = np.fmod((i + 1).astype(np.float32), repeat).astype(np.int64) & 255
    jj = np.fmod((j + 1).astype(np.float32), repeat).astype(np.int64) & 255
    i &= 255
    j &= 255
    x = x - np.floor(x)
    y = y - np.floor(y)
    fx, fy = _fade(x), _fade(y)
    a, b = _PERM[i], _PERM[ii]
    one = _F(1)

    def lerp(t: F32, lo: F32, hi: F32) -> F32:
        out: F32 = lo + t * (hi - lo)
        return out

    bottom = lerp(fx, _grad(_PERM[_PERM[a + j]], x, y), _grad(_PERM[_PERM[b + j]], x - one, y))
    top = lerp(
        fx, _grad(_PERM[_PERM[a + jj]], x, y - one), _grad(_PERM[_PERM[b + jj]], x - one, y - one)
    )
    out: F32 = lerp(fy, bottom, top)
    return out


def pnoise2(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    octaves: int = 1,
    *,
    persistence: float = 0.5,
    lacunarity: float = 2.0,
    repeat: float = 1024.0,
) -> FloatArray:
    """``noise.pnoise2(x, y, octaves)`` elementwise (base 0, the same repeat in x and y)."""
    if octaves < 1:
        raise ValueError(f"octaves: must be at least 1, got {octaves}")
    xs = np.asarray(x, dtype=np.float32)
    ys = np.asarray(y, dtype=np.float32)
    freq, amp, total_amp = _F(1), _F(1), _F(0)
    total = np.zeros(np.broadcast(xs, ys).shape, dtype=np.float32)
    for _ in range(octaves):
        total = total + _noise2(xs * freq, ys * freq, _F(repeat) * freq) * amp
        total_amp = total_amp + amp
        freq = freq * _F(lacunarity)
        amp = amp * _F(persistence)
    if octaves == 1:
        return total.astype(np.float64)
    return (total / total_amp).astype(np.float64)
