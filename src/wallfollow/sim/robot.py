"""The robot body: Stage's Pioneer 3DX footprint and its differential-drive limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wallfollow.errors import WallfollowError

FloatArray = NDArray[np.float64]

# Stage's pioneer3dx body block (pioneer.inc), before Stage scales it to the model's size [m].
PIONEER3DX_BLOCK_M: tuple[tuple[float, float], ...] = (
    (-0.2, 0.12),
    (-0.2, -0.12),
    (-0.12, -0.2555),
    (0.12, -0.2555),
    (0.2, -0.12),
    (0.2, 0.12),
    (0.12, 0.2555),
    (-0.12, 0.2555),
)
PIONEER3DX_SIZE_M = (0.511, 0.4)  # Stage's `size` [m]: length x, width y
PIONEER3DX_ORIGIN_M = (-0.04465, 0.0)  # body centre relative to the centre of rotation [m]
PIONEER2DX_SIZE_M = (0.44, 0.38)
PIONEER2DX_ORIGIN_M = (-0.04, 0.0)


def stage_footprint(
    block_m: tuple[tuple[float, float], ...], size_m: tuple[float, float], origin_m: tuple[float, float]
) -> FloatArray:
    """Polygon (K, 2) [m] in the robot frame, as Stage builds it.

    Stage scales the block's bounding box to ``size`` (x and y independently), centres it, and shifts it
    by the model's ``origin``.
    """
    pts = np.asarray(block_m, dtype=np.float64)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    scale = np.asarray(size_m, dtype=np.float64) / (hi - lo)
    out: FloatArray = (pts - (lo + hi) / 2.0) * scale + np.asarray(origin_m, dtype=np.float64)
    return out


@dataclass(frozen=True)
class RobotModel:
    """A differential-drive robot: footprint polygon and velocity limits (Stage's pioneer defaults)."""

    footprint_m: tuple[tuple[float, float], ...] = tuple(
        (float(x), float(y))
        for x, y in stage_footprint(PIONEER3DX_BLOCK_M, PIONEER3DX_SIZE_M, PIONEER3DX_ORIGIN_M)
    )
    max_speed_mps: float = 0.5  # |v| limit [m/s] (pioneer.inc velocity_bounds)
    max_turn_rate_degps: float = 90.0  # |omega| limit [deg/s]

    def __post_init__(self) -> None:
        if len(self.footprint_m) < 3:
            raise WallfollowError("a robot footprint needs at least 3 points")
        if not (self.max_speed_mps > 0 and self.max_turn_rate_degps > 0):
            raise WallfollowError("velocity limits must be positive")

    @property
    def footprint(self) -> FloatArray:
        """Footprint polygon (K, 2) [m] in the robot frame."""
        return np.asarray(self.footprint_m, dtype=np.float64)

    @property
    def radius_m(self) -> float:
        """Largest distance [m] from the centre of rotation to a footprint point."""
        return float(np.hypot(self.footprint[:, 0], self.footprint[:, 1]).max())

    def clip(self, commands: FloatArray) -> FloatArray:
        """Commands (N, 2) of (v [m/s], omega [rad/s]) clipped to the limits."""
        w_max = math.radians(self.max_turn_rate_degps)
        out = np.empty_like(commands, dtype=np.float64)
        np.clip(commands[:, 0], -self.max_speed_mps, self.max_speed_mps, out=out[:, 0])
        np.clip(commands[:, 1], -w_max, w_max, out=out[:, 1])
        return out


def pioneer3dx() -> RobotModel:
    """Stage's Pioneer 3DX."""
    return RobotModel()


def pioneer2dx() -> RobotModel:
    """Stage's Pioneer 2DX (same body block, smaller size)."""
    pts = stage_footprint(PIONEER3DX_BLOCK_M, PIONEER2DX_SIZE_M, PIONEER2DX_ORIGIN_M)
    return RobotModel(footprint_m=tuple((float(x), float(y)) for x, y in pts))
