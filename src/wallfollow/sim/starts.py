"""Start poses next to a wall: free space at a set distance from a wall, the wall on the robot's left, in a
part of the map that is enclosed and large enough to hold a lap of the wall-following line."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from wallfollow.errors import WallfollowError
from wallfollow.sim.grid import OccupancyGrid

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_MIN_GRADIENT = 0.9  # |grad d| of the distance field; lower means a ridge between walls, no clear wall
_FOUR_CONNECTED = ndimage.generate_binary_structure(2, 1)
_EIGHT_CONNECTED = np.ones((3, 3), dtype=np.bool_)


@dataclass(frozen=True, eq=False)
class StartSampler:
    """Samples poses whose nearest wall is ``distance_m`` (± ``tolerance_m``) away on the left.

    The heading runs along the wall: the distance field's gradient points away from the nearest wall,
    so the wall lies at heading + 90 deg when the heading is the gradient turned 90 deg anticlockwise.
    Candidates where the gradient is weak (ridges equidistant from two walls) are left out, as are cells
    closer than ``min_clearance_m`` to any obstacle (so the body fits).

    Only *enclosed* free space counts: cells free of the walls the laser sees and not connected
    (4-connected) to the map's outside, which is the ring of cells around the grid and any Stage
    ``boundary`` wall, so a building drawn inside a larger bitmap starts robots inside the building, not
    along its outer wall or by the legend. A part that holds one of ``homes_m`` (where the world file puts
    its robots: Stage's cave is an open arena closed only by its boundary) counts as enclosed too. Of those
    parts, only the ones where the wall-following line (the cells ``distance_m`` from a wall) closes into a
    loop around something are kept: a part too small for a lap has no start pose. A loop that encloses
    less than a disc of radius ``min_clearance_m`` (the line of a room barely wider than twice the start
    distance, or inside a hollow obstacle) is no lap.

    Args:
        grid: what the laser sees; the wall to follow is in it.
        distance_m: the wall distance to start at (the paper's delta_w).
        tolerance_m: how far from it a start may be.
        min_clearance_m: no obstacle closer than this [m] to the start's centre.
        where: what to name in the error when the map has no start pose.
        body_grid: what the body hits, on the same frame (None: the laser's layer).
        outside: cells to treat as outside, such as boundary walls (None: none but the grid's edge).
        homes_m: points (x, y) [m] whose free part is a place for robots whatever surrounds it.
    """

    grid: OccupancyGrid
    distance_m: float = 0.75
    tolerance_m: float = 0.05
    min_clearance_m: float = 0.4
    where: str = "map"
    body_grid: OccupancyGrid | None = None
    outside: BoolArray | None = None
    homes_m: tuple[tuple[float, float], ...] = ()

    @cached_property
    def obstacles(self) -> BoolArray:
        """Cells either layer has an obstacle in."""
        if self.body_grid is None or self.body_grid is self.grid:
            return self.grid.occupied
        if self.body_grid.shape != self.grid.shape:
            raise WallfollowError("the laser and body layers of a map must share one frame", self.where)
        return self.grid.occupied | self.body_grid.occupied

    @cached_property
    def enclosed(self) -> BoolArray:
        """Cells free of the walls the laser sees that the map's outside cannot reach."""
        free = ~self.grid.occupied
        passable = free.copy()
        if self.outside is not None:
            passable |= self.outside
        labels, _ = ndimage.label(passable, _FOUR_CONNECTED)
        edge = np.concatenate([labels[0, :], labels[-1, :], labels[:, 0], labels[:, -1]])
        if self.outside is not None:
            edge = np.concatenate([edge, labels[self.outside]])
        exterior = np.isin(labels, np.unique(edge[edge > 0]))
        if self.homes_m:
            parts, _ = ndimage.label(free, _FOUR_CONNECTED)
            hx, hy = self.grid.world_to_cell(*np.asarray(self.homes_m, dtype=np.float64).T)
            at_home = self.grid.contains(hx, hy)
            homes = parts[hy[at_home], hx[at_home]]
            exterior &= ~np.isin(parts, homes[homes > 0])
        return free & ~exterior

    @cached_property
    def lap_parts(self) -> BoolArray:
        """Enclosed cells in parts whose wall-following line closes into a loop around a disc of radius
        ``min_clearance_m`` or more."""
        enclosed = self.enclosed
        labels, n = ndimage.label(enclosed, _FOUR_CONNECTED)
        d = self.grid.clearance_m
        # The line the laser's walls draw: what blocks only the body (a step) stalls a lap, not the line.
        line = enclosed & (np.abs(d - self.distance_m) <= self.tolerance_m) & (d >= self.min_clearance_m)
        keep = np.zeros(n + 1, dtype=np.bool_)
        for part, box in enumerate(ndimage.find_objects(labels), start=1):
            if box is None:
                continue
            own = line[box] & (labels[box] == part)
            if not own.any():
                continue
            inside = ndimage.binary_fill_holes(own, _EIGHT_CONNECTED) & ~own
            if inside.any():
                widest_m = float(ndimage.distance_transform_edt(inside).max()) * self.grid.resolution_m
                keep[part] = widest_m >= self.min_clearance_m
        return np.asarray(keep[labels], dtype=np.bool_)

    @cached_property
    def line_cells(self) -> BoolArray:
        """The wall-following line: free cells ``distance_m`` ± ``tolerance_m`` from a wall, body clear."""
        d = self.grid.clearance_m
        return (
            ~self.obstacles
            & (np.abs(d - self.distance_m) <= self.tolerance_m)
            & (self.clearance_m >= self.min_clearance_m)
        )

    @cached_property
    def clearance_m(self) -> FloatArray:
        """Distance [m] to the nearest obstacle of either layer."""
        if self.obstacles is self.grid.occupied:
            return self.grid.clearance_m
        return OccupancyGrid(self.obstacles, self.grid.resolution_m, self.grid.origin_m).clearance_m

    @cached_property
    def candidates(self) -> FloatArray:
        """All candidate poses (K, 3): cell centres (x [m], y [m]) and heading [rad]."""
        d = self.grid.clearance_m
        gy, gx = np.gradient(ndimage.gaussian_filter(d, 1.0), self.grid.resolution_m)
        mag = np.hypot(gx, gy)
        ok = self.line_cells & (mag >= _MIN_GRADIENT) & self.lap_parts
        iy, ix = np.nonzero(ok)
        if iy.size == 0:
            raise WallfollowError(
                f"no start pose: no free cell lies {self.distance_m} ± {self.tolerance_m} m from a wall in "
                "an enclosed part of the map large enough for a lap of the wall",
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
