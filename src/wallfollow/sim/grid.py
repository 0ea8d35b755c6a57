"""OccupancyGrid: the map as boolean cells on a regular grid, with the distance fields the kernels use."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from wallfollow.errors import WallfollowError
from wallfollow.sim.raster import (
    MAX_BITMAP_PIXELS,
    MAX_COARSE_RESOLUTION_M,
    MAX_MAP_CELLS,
    OBSTACLE_MAX_LEVEL,
    bitmap_cells,
    boundary_cells,
    crop_to_obstacles,
    lattice,
    load_obstacle_pixels,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

STAGE_RESOLUTION_M = 0.02  # Stage's default cell size [m]
__all__ = [
    "MAX_BITMAP_PIXELS",
    "MAX_COARSE_RESOLUTION_M",
    "MAX_MAP_CELLS",
    "OBSTACLE_MAX_LEVEL",
    "STAGE_RESOLUTION_M",
    "OccupancyGrid",
]


def distance_cells(cells: BoolArray) -> FloatArray:
    """``ndimage.distance_transform_edt(cells)`` to the bit: distance [cells] from each cell to the nearest
    False one. Each is the square root of a whole number, so it is summed in integers from the feature
    transform, without the float64 copies of the offsets the transform makes."""
    near = ndimage.distance_transform_edt(cells, return_distances=False, return_indices=True)
    ny, nx = cells.shape
    if max(ny, nx) >= 2**15:  # a squared distance could pass int32's range
        near = near.astype(np.int64)
    near[0] -= np.arange(ny, dtype=near.dtype)[:, None]
    near[1] -= np.arange(nx, dtype=near.dtype)[None, :]
    np.multiply(near, near, out=near)
    squared = near[0]
    squared += near[1]
    return np.asarray(np.sqrt(squared), dtype=np.float64)


@lru_cache(maxsize=4)
def _clearance_m(grid: OccupancyGrid) -> FloatArray:
    """``OccupancyGrid.clearance_m`` of a grid (grids hash by identity)."""
    if not grid.occupied.any():
        return np.full(grid.shape, np.inf)
    return distance_cells(~grid.occupied) * grid.resolution_m


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """Boolean obstacle cells on a regular grid.

    Attributes:
        occupied: shape (ny, nx), ``occupied[iy, ix]``; row 0 is the lowest y.
        resolution_m: cell side [m].
        origin_m: world coordinates [m] of the lower-left corner of cell (0, 0).
    """

    occupied: BoolArray
    resolution_m: float = STAGE_RESOLUTION_M
    origin_m: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if self.occupied.ndim != 2 or self.occupied.dtype != np.bool_ or 0 in self.occupied.shape:
            raise WallfollowError(
                f"occupancy grid must be a non-empty 2-D bool array, got {self.occupied.shape}"
            )
        if not (math.isfinite(self.resolution_m) and self.resolution_m > 0):
            raise WallfollowError(f"resolution must be a positive number of metres, got {self.resolution_m}")
        object.__setattr__(self, "occupied", np.ascontiguousarray(self.occupied))

    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx) in cells."""
        ny, nx = self.occupied.shape
        return int(ny), int(nx)

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) [m]."""
        ny, nx = self.shape
        x0, y0 = self.origin_m
        return (x0, y0, x0 + nx * self.resolution_m, y0 + ny * self.resolution_m)

    @property
    def size_m(self) -> tuple[float, float]:
        """Extent (x, y) [m]."""
        xmin, ymin, xmax, ymax = self.bounds_m
        return (xmax - xmin, ymax - ymin)

    @property
    def obstacle_fraction(self) -> float:
        """Share of cells that are obstacles."""
        return float(self.occupied.mean())

    def world_to_cell(self, x_m: FloatArray | float, y_m: FloatArray | float) -> tuple[IntArray, IntArray]:
        """Indices (ix, iy) of the cells containing the points; may lie outside the grid."""
        ix = np.floor((np.asarray(x_m, dtype=np.float64) - self.origin_m[0]) / self.resolution_m)
        iy = np.floor((np.asarray(y_m, dtype=np.float64) - self.origin_m[1]) / self.resolution_m)
        return ix.astype(np.int64), iy.astype(np.int64)

    def cell_to_world(self, ix: IntArray | int, iy: IntArray | int) -> tuple[FloatArray, FloatArray]:
        """World coordinates [m] of the centres of cells (ix, iy)."""
        x = self.origin_m[0] + (np.asarray(ix, dtype=np.float64) + 0.5) * self.resolution_m
        y = self.origin_m[1] + (np.asarray(iy, dtype=np.float64) + 0.5) * self.resolution_m
        return x, y

    def contains(self, ix: IntArray, iy: IntArray) -> BoolArray:
        """Whether cell indices lie inside the grid."""
        ny, nx = self.shape
        return (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)

    def is_free(self, x_m: FloatArray, y_m: FloatArray) -> BoolArray:
        """Whether the points lie in free cells (outside the grid counts as free, as in Stage)."""
        ix, iy = self.world_to_cell(x_m, y_m)
        inside = self.contains(ix, iy)
        free = np.ones(ix.shape, dtype=np.bool_)
        free[inside] = ~self.occupied[iy[inside], ix[inside]]
        return free

    @property
    def clearance_m(self) -> FloatArray:
        """Euclidean distance [m] from each cell centre to the nearest obstacle cell centre (0 on obstacles).

        A grid with no obstacle at all gets +inf everywhere. Found once and kept while the grid is one of
        the last few asked: a map's setup asks for it several times in a row, and a run that trains on
        hundreds of maps should not keep 8 bytes a cell of each once its map is set up.
        """
        return _clearance_m(self)

    @cached_property
    def clearance_lb_m(self) -> FloatArray:
        """Lower bound [m] on the distance from any point of a cell to any obstacle cell.

        The distance between cell centres overstates it by at most half a diagonal at each end, so this is
        ``clearance_m - sqrt(2) * resolution``; the kernels use it to skip free space safely.
        """
        return np.ascontiguousarray(self.clearance_m - math.sqrt(2.0) * self.resolution_m)

    @cached_property
    def free_radius(self) -> NDArray[np.uint8]:
        """The kernels' one-byte map: 0 on obstacles, else 1 + floor(clearance_lb_m / resolution) (<= 255)."""
        cells = self.clearance_m - math.sqrt(2.0) * self.resolution_m  # clearance_lb_m, not kept
        np.maximum(cells, 0.0, out=cells)
        np.divide(cells, self.resolution_m, out=cells)
        np.floor(cells, out=cells)
        np.minimum(cells, 254, out=cells)
        cells += 1
        out = cells.astype(np.uint8)
        out[self.occupied] = 0
        return out

    @classmethod
    def from_bitmap(
        cls,
        bitmap: Path,
        size_m: tuple[float, float],
        pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
        boundary: bool = False,
        resolution_m: float = STAGE_RESOLUTION_M,
        where: str | None = None,
    ) -> OccupancyGrid:
        """Rasterise a floorplan bitmap as Stage places it.

        The bounding box of obstacle pixels is scaled to ``size_m`` (x and y independently), centred on
        ``pose`` (x [m], y [m]) and turned by its yaw [deg], on Stage's cell lattice (anchored at the world
        origin). A cell is an obstacle if any obstacle pixel overlaps it, so thin walls survive
        downsampling. ``boundary`` adds walls on the outermost cells, as Stage's ``boundary 1`` does.
        """
        obstacle = crop_to_obstacles(load_obstacle_pixels(bitmap, where))
        size_x_m, size_y_m = float(size_m[0]), float(size_m[1])
        if not (size_x_m > 0 and size_y_m > 0 and math.isfinite(size_x_m) and math.isfinite(size_y_m)):
            raise WallfollowError(f"floorplan size must be positive, got {size_m}", where or str(bitmap))
        if not all(math.isfinite(v) for v in pose):
            raise WallfollowError(f"floorplan pose must be finite, got {pose}", where or str(bitmap))
        centre, size = (float(pose[0]), float(pose[1])), (size_x_m, size_y_m)
        yaw_deg = float(pose[2])
        cells = bitmap_cells(obstacle, size, centre, yaw_deg, resolution_m)
        if boundary:
            cells.patches += boundary_cells(obstacle.shape, size, centre, yaw_deg, resolution_m).patches
        frame = cells.bounds()
        if frame is None:  # no obstacle pixel at all: the map's box, free
            i0, _ = lattice(centre[0] - size_x_m / 2.0, resolution_m)
            j0, _ = lattice(centre[1] - size_y_m / 2.0, resolution_m)
            frame = (
                i0,
                j0,
                i0 + max(1, round(size_x_m / resolution_m)),
                j0 + max(1, round(size_y_m / resolution_m)),
            )
        origin = (frame[0] * resolution_m, frame[1] * resolution_m)
        return cls(cells.paint(frame), resolution_m, origin)

    @classmethod
    def union(cls, grids: Sequence[OccupancyGrid]) -> OccupancyGrid:
        """One grid covering several (same resolution); a cell is an obstacle if it is in any of them."""
        if not grids:
            raise WallfollowError("no floorplan to build a map from")
        res = grids[0].resolution_m
        if len(grids) == 1:
            return grids[0]
        xmin = min(g.bounds_m[0] for g in grids)
        ymin = min(g.bounds_m[1] for g in grids)
        xmax = max(g.bounds_m[2] for g in grids)
        ymax = max(g.bounds_m[3] for g in grids)
        nx = int(math.ceil((xmax - xmin) / res - 1e-6))
        ny = int(math.ceil((ymax - ymin) / res - 1e-6))
        cells = np.zeros((ny, nx), dtype=np.bool_)
        for g in grids:
            gy, gx = g.shape
            ox = min(max(round((g.origin_m[0] - xmin) / res), 0), nx - gx)
            oy = min(max(round((g.origin_m[1] - ymin) / res), 0), ny - gy)
            cells[oy : oy + gy, ox : ox + gx] |= g.occupied
        return cls(cells, res, (xmin, ymin))
