"""OccupancyGrid: the map as boolean cells, built from Stage floorplan bitmaps the way Stage places them."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError
from scipy import ndimage

from wallfollow.errors import WallfollowError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

STAGE_RESOLUTION_M = 0.02  # Stage's default cell size [m]
# Limits, checked before anything is allocated. A grid's distance fields take ~40 bytes a cell: a 1200 x 600 m
# floor at 0.1 m (72 million cells) loads in about a minute and 3.7 GB; 200 million took 10 GB.
MAX_MAP_CELLS = 100_000_000
MAX_BITMAP_PIXELS = 89_478_485  # Pillow's decompression-bomb threshold (Image.MAX_IMAGE_PIXELS)
MAX_COARSE_RESOLUTION_M = 0.25  # the coarsest cells worth suggesting (maps.MAX_RESOLUTION_M)
OBSTACLE_MAX_LEVEL = 127  # a pixel whose first channel is <= this is an obstacle (Stage's rule)
_EDGE_TOLERANCE = 1e-9  # [pixels] so that a cell exactly on a pixel edge does not take in its neighbour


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

    @cached_property
    def clearance_m(self) -> FloatArray:
        """Euclidean distance [m] from each cell centre to the nearest obstacle cell centre (0 on obstacles).

        A grid with no obstacle at all gets +inf everywhere.
        """
        if not self.occupied.any():
            return np.full(self.shape, np.inf)
        dist = ndimage.distance_transform_edt(~self.occupied)
        return np.asarray(dist, dtype=np.float64) * self.resolution_m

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
        cells = np.floor(np.maximum(self.clearance_lb_m, 0.0) / self.resolution_m)
        out = (1 + np.minimum(cells, 254)).astype(np.uint8)
        out[self.occupied] = 0
        return np.ascontiguousarray(out)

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

        The bounding box of obstacle pixels is scaled to ``size_m`` (x and y independently) and centred on
        ``pose`` (x [m], y [m], yaw [deg]; yaw must be a multiple of 90). A cell is an obstacle if any
        obstacle pixel overlaps it, so thin walls survive downsampling. ``boundary`` adds walls on the
        outermost cells, as Stage's ``boundary 1`` does.
        """
        obstacle = _load_obstacle_pixels(bitmap, where)
        rows = np.flatnonzero(obstacle.any(axis=1))
        cols = np.flatnonzero(obstacle.any(axis=0))
        if rows.size:
            obstacle = obstacle[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
        size_x_m, size_y_m = float(size_m[0]), float(size_m[1])
        if not (size_x_m > 0 and size_y_m > 0 and math.isfinite(size_x_m) and math.isfinite(size_y_m)):
            raise WallfollowError(f"floorplan size must be positive, got {size_m}", where or str(bitmap))
        quarter_turns = _quarter_turns(pose[2], where or str(bitmap))
        cells = _rasterise(obstacle, size_x_m, size_y_m, resolution_m, where or str(bitmap))
        if boundary:
            cells[0, :] = cells[-1, :] = True
            cells[:, 0] = cells[:, -1] = True
        cells = np.rot90(cells, -quarter_turns)  # rows run up (y), so rot90 turns clockwise
        ny, nx = cells.shape
        origin = (pose[0] - nx * resolution_m / 2.0, pose[1] - ny * resolution_m / 2.0)
        return cls(np.ascontiguousarray(cells), resolution_m, origin)

    @classmethod
    def union(cls, grids: Sequence[OccupancyGrid], where: str = "the floorplans together") -> OccupancyGrid:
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
        check_cells((xmax - xmin) / res, (ymax - ymin) / res, res, where)
        nx = int(math.ceil((xmax - xmin) / res - 1e-6))
        ny = int(math.ceil((ymax - ymin) / res - 1e-6))
        cells = np.zeros((ny, nx), dtype=np.bool_)
        for g in grids:
            gy, gx = g.shape
            ox = min(max(round((g.origin_m[0] - xmin) / res), 0), nx - gx)
            oy = min(max(round((g.origin_m[1] - ymin) / res), 0), ny - gy)
            cells[oy : oy + gy, ox : ox + gx] |= g.occupied
        return cls(cells, res, (xmin, ymin))


def check_cells(nx_cells: float, ny_cells: float, resolution_m: float, where: str) -> None:
    """Refuse a grid of more than ``MAX_MAP_CELLS`` cells (or a non-finite count) before allocating it."""
    cells = nx_cells * ny_cells
    if math.isfinite(cells) and cells <= MAX_MAP_CELLS:
        return
    area_m2 = cells * resolution_m**2
    coarsest = math.sqrt(area_m2 / MAX_MAP_CELLS) if math.isfinite(area_m2) else math.inf
    if coarsest <= MAX_COARSE_RESOLUTION_M:
        fix = (
            f"use a coarser resolution (at least {math.ceil(coarsest * 1000) / 1000:g} m: --resolution, the "
            "stage's resolution_m, or the world file's resolution) or a smaller floorplan size"
        )
    else:
        fix = f"even {MAX_COARSE_RESOLUTION_M:g} m cells are too many: is the floorplan's size in metres?"
    raise WallfollowError(
        f"the map would have {_count(cells)} cells ({_count(nx_cells)} x {_count(ny_cells)} at "
        f"{resolution_m:g} m), more than the limit of {MAX_MAP_CELLS:,}; {fix}",
        where,
    )


def _count(n: float) -> str:
    return f"{n:,.0f}" if n < 1e15 else f"{n:.3g}"


def _load_obstacle_pixels(bitmap: Path, where: str | None) -> BoolArray:
    """Obstacle mask of a bitmap, image orientation (row 0 at the top); its size is checked first."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            img = Image.open(bitmap)
        with img:
            width_px, height_px = img.size
            if width_px * height_px > MAX_BITMAP_PIXELS:
                raise Image.DecompressionBombError(f"{width_px} x {height_px}")
            img.load()
            if img.mode in ("I", "I;16", "I;16B", "I;16L", "F"):
                arr = np.asarray(img, dtype=np.float64)
                level = arr / (65535.0 if img.mode.startswith("I;16") else max(float(arr.max()), 1.0)) * 255.0
            else:
                level = np.asarray(img.convert("RGB"))[..., 0].astype(np.float64)
    except FileNotFoundError:
        raise WallfollowError(f"bitmap not found: {bitmap}", where or str(bitmap)) from None
    except (Image.DecompressionBombError, Image.DecompressionBombWarning):
        raise WallfollowError(
            f"bitmap {bitmap} has more than the limit of {MAX_BITMAP_PIXELS:,} pixels; downscale it (the "
            "floorplan's size, not its pixels, sets the map's extent)",
            where or str(bitmap),
        ) from None
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as exc:
        raise WallfollowError(f"cannot read bitmap {bitmap}: {exc}", where or str(bitmap)) from None
    if level.ndim != 2 or 0 in level.shape:
        raise WallfollowError(f"bitmap {bitmap} has no pixels", where or str(bitmap))
    return np.asarray(level <= OBSTACLE_MAX_LEVEL)


def _quarter_turns(yaw_deg: float, where: str) -> int:
    turns = yaw_deg / 90.0
    if not math.isfinite(turns) or abs(turns - round(turns)) > 1e-9:
        raise WallfollowError(f"floorplan yaw {yaw_deg} deg is not supported: use a multiple of 90", where)
    return int(round(turns)) % 4


def _rasterise(
    obstacle: BoolArray, size_x_m: float, size_y_m: float, resolution_m: float, where: str
) -> BoolArray:
    """Cells (row 0 = lowest y) that any obstacle pixel overlaps, for the image stretched to the size."""
    height_px, width_px = obstacle.shape
    check_cells(size_x_m / resolution_m, size_y_m / resolution_m, resolution_m, where)
    nx = max(1, int(math.ceil(size_x_m / resolution_m - 1e-6)))
    ny = max(1, int(math.ceil(size_y_m / resolution_m - 1e-6)))
    px_per_m_x = width_px / size_x_m
    px_per_m_y = height_px / size_y_m
    # Summed-area table: obstacle pixels in any rectangle in O(1).
    table = np.zeros((height_px + 1, width_px + 1), dtype=np.int64)
    table[1:, 1:] = np.cumsum(np.cumsum(obstacle, axis=0), axis=1)
    edges_x = np.arange(nx + 1) * resolution_m * px_per_m_x
    col_lo = np.clip(np.floor(edges_x[:-1] + _EDGE_TOLERANCE), 0, width_px).astype(np.int64)
    col_hi = np.clip(np.ceil(edges_x[1:] - _EDGE_TOLERANCE), 0, width_px).astype(np.int64)
    edges_y = np.arange(ny + 1) * resolution_m * px_per_m_y  # from the bottom of the image
    row_lo = np.clip(np.floor(height_px - edges_y[1:] + _EDGE_TOLERANCE), 0, height_px).astype(np.int64)
    row_hi = np.clip(np.ceil(height_px - edges_y[:-1] - _EDGE_TOLERANCE), 0, height_px).astype(np.int64)
    col_hi = np.maximum(col_hi, np.minimum(col_lo + 1, width_px))
    row_hi = np.maximum(row_hi, np.minimum(row_lo + 1, height_px))
    r0, r1 = row_lo[:, None], row_hi[:, None]
    c0, c1 = col_lo[None, :], col_hi[None, :]
    counts = table[r1, c1] - table[r0, c1] - table[r1, c0] + table[r0, c0]
    return np.asarray(counts > 0)
