"""The point paths of the studies: seed 001's 12-point path (its Table 2 is not in the extracted
text: defined here) and seed 000's eight teach points (Table 2, partly readable).

    SEED001_PATH.points_m      # (13, 3): point 0 (the start) and points 1..12, m, base frame
    SEED001_PATH.times_s       # (13,): when the desired position reaches each point
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from host.errors import HilbridgeError


class PathError(HilbridgeError, ValueError):
    """A path that cannot be followed as given (too few points, times that do not increase, no
    length)."""


@dataclass(frozen=True)
class TimedPath:
    """Points (m, base frame) and the times (s) the desired position reaches them; point 0 is
    where the arm starts. Tuples, so a path can key a cache."""

    name: str
    times: tuple[float, ...]
    points: tuple[tuple[float, float, float], ...]
    source: str = ""

    def __post_init__(self):
        if len(self.times) != len(self.points) or len(self.times) < 2:
            raise PathError(f"path {self.name}: one time per point, at least two points")
        if any(b <= a for a, b in zip(self.times, self.times[1:], strict=False)):
            raise PathError(f"path {self.name}: times must increase")
        if np.ptp(np.asarray(self.points, dtype=float), axis=0).max() == 0.0:
            raise PathError(f"path {self.name}: no length (every point at {self.points[0]})")

    @property
    def times_s(self) -> np.ndarray:
        return np.asarray(self.times, dtype=float)

    @property
    def points_m(self) -> np.ndarray:
        return np.asarray(self.points, dtype=float)

    @property
    def duration_s(self) -> float:
        return self.times[-1] - self.times[0]


# Seed 001 section 4: "the robot's endpoint moves in a sequential manner from its initial position
# at point 0 to point 12"; its Table 2 (the points) is not in the extracted text. These 12 points
# (and the return to point 0 as point 12) were chosen by a seeded random search over points
# 1.1..1.85 m from the shoulder, base angle within +-100 deg, elevation -10..60 deg (inside the
# joint ranges, away from the stretched and folded singularities), 4 s a segment, for the seed's
# ratios between the initial objectives (Table 4: step 911.48 / sinusoidal 351.34 / sigmoid
# 532.45 = 2.59 : 1 : 1.52) with k = 25 N/m, b = 3 N s/m and i = SEED001_I: here 13.7 / 5.18 /
# 7.35 m^2 s = 2.65 : 1 : 1.42 (docs/impedance.md; tests/test_impedance_model.py pins the order
# and the ratios' band). The magnitudes are 1/66 of the seed's: docs/impedance.md says why.
SEED001_SEGMENT_S = 4.0
SEED001_I = 1.0  # N/(m s): Table 4's initial i is not in the extraction
SEED001_PATH = TimedPath(
    name="seed001-12",
    times=tuple(SEED001_SEGMENT_S * k for k in range(13)),
    points=(
        (1.2, 0.0, 1.2),
        (-0.04, -0.74, 1.37),
        (0.95, -0.43, 1.56),
        (0.91, -0.11, 1.66),
        (1.63, -0.31, 0.86),
        (0.21, -1.15, 0.58),
        (0.06, -0.94, 1.1),
        (0.86, 0.66, 1.73),
        (1.37, 0.76, 1.05),
        (1.34, -0.02, 0.56),
        (0.99, -0.02, 0.99),
        (1.01, 1.1, 0.62),
        (1.2, 0.0, 1.2),
    ),
    source="seed 001 section 4 (points 0..12; Table 2 not in the extraction): chosen here",
)
