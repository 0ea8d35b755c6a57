"""The Pioneer 3DX's sonar ring as Stage defines it, and a region of its transducers read as near / clear.

Stage's ``pioneer.inc`` (``p3dx_sonar``) gives the 16 transducers' poses [x m, y m, yaw deg] relative to
the robot's pose (the centre of rotation: the ring is a child model, and a child is placed from its
parent's pose, not from the body's ``origin``), and ``p3dxsonar``'s ``view [0.1 5.0 30]``: range bounds
0.1-5.0 m and a 30 deg cone. Stage models a ranger sensor of ``samples 1`` (``p2dxsonar`` says so; it is
the default, and ``p3dxsonar`` sets no other) as one ray along the transducer's heading: the cone is only
drawn. A reading is the ray's first hit, capped at the maximum range and floored at the minimum
(``range = max(hit, range_min)``, Stage's ``ModelRanger::Update``). wallfollow does the same, each ray
traced by the laser's own ray walk (``sim/_kernels._trace``) in the sonar's own layer: the ring stands
0.03 m below the body's top, so its rays run at about 0.2 m, under the laser's, and meet what lies between
(another Pioneer's 0.22 m body; ``sim/worldfile`` finds the height, ``sim/layers`` the layer).

A region of transducers reads *near* when its smallest reading is below ``near_m``, else *clear*: one
extra binary digit of the state, for the corner the laser cannot see. With ``clear_m`` (hysteresis) a
smallest reading within [near_m, clear_m] is *between*: the sensor's part of a Schmitt trigger, memoryless
here; the task, which knows the last state and where an episode starts, keeps the bit's value there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.errors import WallfollowError

FloatArray = NDArray[np.float64]

# Stage's p3dx_sonar (pioneer.inc): transducer 0-15 as (x [m], y [m], yaw [deg]) in the robot frame.
P3DX_SONAR_POSES: tuple[tuple[float, float, float], ...] = (
    (0.069, 0.136, 90.0),
    (0.114, 0.119, 50.0),
    (0.148, 0.078, 30.0),
    (0.166, 0.027, 10.0),
    (0.166, -0.027, -10.0),
    (0.148, -0.078, -30.0),
    (0.114, -0.119, -50.0),
    (0.069, -0.136, -90.0),
    (-0.157, -0.136, -90.0),
    (-0.203, -0.119, -130.0),
    (-0.237, -0.078, -150.0),
    (-0.255, -0.027, -170.0),
    (-0.255, 0.027, 170.0),
    (-0.237, 0.078, 150.0),
    (-0.103, 0.119, 130.0),
    (-0.157, 0.136, 90.0),
)
P3DX_SONAR_MIN_RANGE_M = 0.1  # p3dxsonar view [0.1 5.0 30]: range min [m]
P3DX_SONAR_MAX_RANGE_M = 5.0  # range max [m]
NEAR, CLEAR = 1, 0  # the region's two classes; CLEAR is 0, so a clear reading adds nothing to the state
BETWEEN = 2  # with clear_m: the smallest reading within [near_m, clear_m], the bit keeps its last value


@dataclass(frozen=True)
class SonarRegion:
    """The transducers ``transducers`` (indices into Stage's p3dx_sonar) as one near / clear region."""

    transducers: tuple[int, ...]
    near_m: float  # near: the smallest reading is below this [m]
    min_range_m: float = P3DX_SONAR_MIN_RANGE_M
    max_range_m: float = P3DX_SONAR_MAX_RANGE_M
    clear_m: float | None = None  # hysteresis: BETWEEN up to this [m] (> near_m); None: NEAR or CLEAR only

    def __post_init__(self) -> None:
        n = len(P3DX_SONAR_POSES)
        if not self.transducers or any(not 0 <= t < n for t in self.transducers):
            raise WallfollowError(
                f"sonar transducers must be indices 0-{n - 1}, got {list(self.transducers)}"
            )
        if len(set(self.transducers)) != len(self.transducers):
            raise WallfollowError(f"sonar transducers must be distinct, got {list(self.transducers)}")
        if not (0 <= self.min_range_m < self.max_range_m and math.isfinite(self.max_range_m)):
            raise WallfollowError(
                f"sonar range must be 0 <= min < max, got {self.min_range_m}, {self.max_range_m}"
            )
        if not (self.min_range_m < self.near_m <= self.max_range_m):
            raise WallfollowError(
                f"sonar near_m must be in ({self.min_range_m}, {self.max_range_m}] m, got {self.near_m}"
            )
        if self.clear_m is not None and not (self.near_m < self.clear_m <= self.max_range_m):
            raise WallfollowError(
                f"sonar clear_m must be in ({self.near_m}, {self.max_range_m}] m, got {self.clear_m}"
            )

    @cached_property
    def origins_m(self) -> FloatArray:
        """Each transducer's position (x, y) [m] in the robot frame, (K, 2)."""
        return np.array([P3DX_SONAR_POSES[t][:2] for t in self.transducers], dtype=np.float64)

    @cached_property
    def yaws_deg(self) -> FloatArray:
        """Each transducer's heading [deg] relative to the robot's, (K,)."""
        return np.array([P3DX_SONAR_POSES[t][2] for t in self.transducers], dtype=np.float64)

    def kernel_args(self) -> tuple[Any, ...]:
        """The transducers' part of the kernels' sonar group (``sim/_kernels._sonar_class``; the World puts
        its sonar layer in front): (origins (K, 2) [m], cos (K,), sin (K,)
        of the headings, the one beam's region [0], max range [m], near_m [m], clear_m [m] (near_m without
        hysteresis), a (1,) class buffer). Each transducer is a one-beam laser at its own pose, its region
        LOW below near_m, HIGH above clear_m: the minimum range only floors a reading below near_m, so the
        class does not need it."""
        yaw = np.radians(self.yaws_deg)
        region = np.zeros(1, dtype=np.int64)
        buffer = np.zeros(1, dtype=np.int8)
        clear_m = self.near_m if self.clear_m is None else self.clear_m
        cos, sin = np.cos(yaw), np.sin(yaw)
        return (self.origins_m, cos, sin, region, self.max_range_m, self.near_m, clear_m, buffer)

    def classify_readings(self, readings_m: FloatArray) -> NDArray[np.int8]:
        """Class (N,) of full readings (N, K): NEAR if the smallest is below ``near_m``, BETWEEN if it is
        at most ``clear_m`` (with hysteresis), else CLEAR."""
        smallest = readings_m.min(axis=1)
        out: NDArray[np.int8] = np.where(smallest < self.near_m, NEAR, CLEAR).astype(np.int8)
        if self.clear_m is not None:
            out[(smallest >= self.near_m) & (smallest <= self.clear_m)] = BETWEEN
        return out
