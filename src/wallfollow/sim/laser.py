"""The laser range finder: a SICK LMS200 as the paper mounts it, and range classes by angular region."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from wallfollow.errors import WallfollowError
from wallfollow.sim import _kernels
from wallfollow.sim.grid import OccupancyGrid

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class LaserSpec:
    """A planar laser; defaults are the paper's SICK LMS200, its centre beam 45 deg left of the heading."""

    fov_deg: float = 180.0  # field of view; first and last beams exactly at its ends
    beams: int = 181
    max_range_m: float = 8.0
    mount_x_m: float = 0.0  # laser position in the robot frame [m]
    mount_y_m: float = 0.0
    mount_yaw_deg: float = 45.0  # centre beam, counter-clockwise from the heading
    noise_std_m: float = 0.0  # Gaussian range noise [m]; 0 = exact ranges

    def __post_init__(self) -> None:
        if not (0 < self.fov_deg <= 360):
            raise WallfollowError(f"laser fov_deg must be in (0, 360], got {self.fov_deg}")
        if self.beams < 1:
            raise WallfollowError(f"laser needs at least one beam, got {self.beams}")
        if not (self.max_range_m > 0 and math.isfinite(self.max_range_m)):
            raise WallfollowError(f"laser max_range_m must be positive, got {self.max_range_m}")
        if not (self.noise_std_m >= 0):
            raise WallfollowError(f"laser noise_std_m must be >= 0, got {self.noise_std_m}")

    @cached_property
    def bearings_deg(self) -> FloatArray:
        """Beam directions [deg] relative to the robot heading (mount yaw included)."""
        if self.beams == 1:
            return np.array([self.mount_yaw_deg])
        k = np.arange(self.beams, dtype=np.float64)
        return self.mount_yaw_deg - self.fov_deg / 2.0 + k * (self.fov_deg / (self.beams - 1))

    @cached_property
    def beam_cos(self) -> FloatArray:
        return np.cos(np.radians(self.bearings_deg))

    @cached_property
    def beam_sin(self) -> FloatArray:
        return np.sin(np.radians(self.bearings_deg))

    @property
    def mount(self) -> FloatArray:
        """Laser position (x, y) [m] in the robot frame."""
        return np.array([self.mount_x_m, self.mount_y_m])


@dataclass(frozen=True)
class RangeRegions:
    """Angular regions of a laser and the two thresholds that make each region's minimum range a class.

    Classes: 0 (LOW) if r < low_m, 1 (GOOD) if low_m <= r <= high_m, 2 (HIGH) if r > high_m. Region i
    holds the beams whose bearing (relative to the heading) lies in [bounds_deg[i], bounds_deg[i+1]), the
    last region closed at its upper end.
    """

    bounds_deg: tuple[float, ...]
    low_m: float
    high_m: float

    def __post_init__(self) -> None:
        b = self.bounds_deg
        if len(b) < 2 or any(not (b[i] < b[i + 1]) for i in range(len(b) - 1)):
            raise WallfollowError(f"region bounds must be at least two increasing angles, got {list(b)}")
        if not (0 <= self.low_m <= self.high_m):
            raise WallfollowError(
                f"range thresholds must satisfy 0 <= low <= high, got {self.low_m}, {self.high_m}"
            )

    @property
    def n_regions(self) -> int:
        return len(self.bounds_deg) - 1

    def region_of_beam(self, bearings_deg: FloatArray) -> IntArray:
        """Region index of each beam, -1 for beams outside every region."""
        b = np.asarray(self.bounds_deg)
        idx = np.searchsorted(b, bearings_deg, side="right") - 1
        idx[bearings_deg == b[-1]] = len(b) - 2
        idx[(bearings_deg < b[0]) | (bearings_deg > b[-1])] = -1
        return idx.astype(np.int64)

    def classify_ranges(self, ranges_m: FloatArray, bearings_deg: FloatArray) -> NDArray[np.int8]:
        """Classes (N, regions) from full scans (N, beams): the reference the fast path must equal."""
        regions = self.region_of_beam(bearings_deg)
        out = np.empty((ranges_m.shape[0], self.n_regions), dtype=np.int8)
        for r in range(self.n_regions):
            beams = regions == r
            if not beams.any():
                raise WallfollowError(
                    f"region {r + 1} [{self.bounds_deg[r]}, {self.bounds_deg[r + 1]}] deg has no beam"
                )
            m = ranges_m[:, beams].min(axis=1)
            out[:, r] = np.where(m < self.low_m, 0, np.where(m > self.high_m, 2, 1))
        return out


def regions_from_bounds(bounds_deg: Sequence[float], low_m: float, high_m: float) -> RangeRegions:
    """Convenience constructor from any sequence of bounds."""
    return RangeRegions(tuple(float(x) for x in bounds_deg), float(low_m), float(high_m))


def cast_rays(
    grid: OccupancyGrid, starts_m: FloatArray, angles_rad: FloatArray, max_range_m: float
) -> FloatArray:
    """Range [m] of single rays from ``starts_m`` (k, 2) at world angles ``angles_rad`` (k,), capped."""
    starts = np.ascontiguousarray(np.asarray(starts_m, dtype=np.float64).reshape(-1, 2))
    angles = np.ascontiguousarray(np.asarray(angles_rad, dtype=np.float64).reshape(-1))
    if angles.shape[0] != starts.shape[0] or not (np.isfinite(starts).all() and np.isfinite(angles).all()):
        raise WallfollowError("cast_rays needs finite starts (k, 2) and angles (k,)")
    if not (max_range_m > 0 and math.isfinite(max_range_m)):
        raise WallfollowError(f"max_range_m must be positive, got {max_range_m}")
    out = np.empty(starts.shape[0])
    _kernels.cast_rays(
        grid.free_radius,
        grid.resolution_m,
        grid.origin_m[0],
        grid.origin_m[1],
        starts,
        angles,
        max_range_m,
        out,
    )
    return out
