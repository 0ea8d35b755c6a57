"""Start poses next to a wall: free space at a set distance from a wall, the wall on the robot's left."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from wallfollow.errors import WallfollowError
from wallfollow.sim.grid import OccupancyGrid

FloatArray = NDArray[np.float64]

_MIN_GRADIENT = 0.9  # |grad d| of the distance field; lower means a ridge between walls, no clear wall


@dataclass(frozen=True, eq=False)
class StartSampler:
    """Samples poses whose nearest wall is ``distance_m`` (± ``tolerance_m``) away on the left.

    The heading runs along the wall: the distance field's gradient points away from the nearest wall,
    so the wall lies at heading + 90 deg when the heading is the gradient turned 90 deg anticlockwise.
    Candidates where the gradient is weak (ridges equidistant from two walls) are left out, as are cells
    closer than ``min_clearance_m`` to any obstacle (so the body fits).

    Args:
        grid: the map.
        distance_m: the wall distance to start at (the paper's delta_w).
        tolerance_m: how far from it a start may be.
        min_clearance_m: no obstacle closer than this [m] to the start's centre.
        where: what to name in the error when the map has no start pose.
    """

    grid: OccupancyGrid
    distance_m: float = 0.75
    tolerance_m: float = 0.05
    min_clearance_m: float = 0.4
    where: str = "map"

    @cached_property
    def candidates(self) -> FloatArray:
        """All candidate poses (K, 3): cell centres (x [m], y [m]) and heading [rad]."""
        d = self.grid.clearance_m
        gy, gx = np.gradient(ndimage.gaussian_filter(d, 1.0), self.grid.resolution_m)
        mag = np.hypot(gx, gy)
        ok = (
            ~self.grid.occupied
            & (np.abs(d - self.distance_m) <= self.tolerance_m)
            & (d >= self.min_clearance_m)
            & (mag >= _MIN_GRADIENT)
        )
        iy, ix = np.nonzero(ok)
        if iy.size == 0:
            raise WallfollowError(
                f"no start pose: no free cell lies {self.distance_m} ± {self.tolerance_m} m from a wall",
                self.where,
            )
        x, y = self.grid.cell_to_world(ix, iy)
        away = np.arctan2(gy[iy, ix], gx[iy, ix])  # direction away from the wall
        heading = (away + np.pi / 2.0 + np.pi) % (2 * np.pi) - np.pi  # wall at heading + 90 deg
        return np.stack([x, y, heading], axis=1)

    @property
    def count(self) -> int:
        return int(self.candidates.shape[0])

    def sample(self, rng: np.random.Generator, n: int = 1) -> FloatArray:
        """``n`` start poses (n, 3), drawn uniformly over the candidates from ``rng``."""
        cand = self.candidates
        idx = rng.integers(0, cand.shape[0], size=n)
        return cand[idx].copy()
