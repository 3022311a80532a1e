"""The paper's fitness rule: forward displacement, unless the robot fell or its gait had
outliers.

``E/evaluator.py:83-84`` and ``CI/fitness_functions.py:30-69``: the fitness is 0 when more
than one of the distances between consecutive 5-Hz samples of the core's x-y position lies
outside [Q1 - 2.5 IQR, Q3 + 2.5 IQR] (numpy's linear percentiles), else the core's
displacement along the direction of travel, itself 0 when the core ends below z = -1 (off
the terrain). The first distance is measured from the world origin, where the robot starts
(so it is 0), as the paper's loop starts from ``Vector3([0, 0, 0])``. The outlier test comes
first in the paper's code, so a robot that both fell and had outliers is recorded as
zeroed by ``outliers``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
ZeroedBy = Literal["outliers", "fall", "unstable"]
OUTLIER_IQR = 2.5
FALL_Z = -1.0
MAX_OUTLIERS = 1


@dataclass(frozen=True, slots=True)
class Score:
    fitness: float
    displacement: float
    outliers: int
    zeroed_by: ZeroedBy | None


def count_outliers(xy: FloatArray) -> int:
    """Outliers among the step lengths of a track of x-y samples (rows), the first step
    taken from the origin."""
    previous = np.vstack([np.zeros((1, 2)), xy[:-1]])
    distances = np.sqrt(((previous - xy) ** 2).sum(axis=1))
    q1, q3 = np.percentile(distances, 25), np.percentile(distances, 75)
    iqr = q3 - q1
    low, high = q1 - OUTLIER_IQR * iqr, q3 + OUTLIER_IQR * iqr
    return int(np.count_nonzero((distances < low) | (distances > high)))


def paper_score(track: FloatArray, displacement: float, end_z: float) -> Score:
    """``track``: the core's x-y at every sample, the start and the end included."""
    outliers = count_outliers(track)
    if outliers > MAX_OUTLIERS:
        return Score(0.0, displacement, outliers, "outliers")
    if end_z < FALL_Z:
        return Score(0.0, displacement, outliers, "fall")
    return Score(displacement, displacement, outliers, None)
