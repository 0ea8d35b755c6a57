"""The start sampler as it was first written (each step the plain scipy/numpy way: a distance transform
per field, hole filling by repeated dilation, the gradient of the whole map): the reference the faster
``sim/starts.py`` must equal bit for bit."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from wallfollow.sim.grid import OccupancyGrid

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_FOUR = ndimage.generate_binary_structure(2, 1)
_EIGHT = np.ones((3, 3), dtype=np.bool_)


def clearance_m(occupied: BoolArray, resolution_m: float) -> FloatArray:
    """Distance [m] from each cell centre to the nearest obstacle cell centre (inf with no obstacle)."""
    if not occupied.any():
        return np.full(occupied.shape, np.inf)
    return np.asarray(ndimage.distance_transform_edt(~occupied), dtype=np.float64) * resolution_m


def free_radius(occupied: BoolArray, resolution_m: float) -> NDArray[np.uint8]:
    """The kernels' one-byte map of free cells around each cell."""
    lb = clearance_m(occupied, resolution_m) - np.sqrt(2.0) * resolution_m
    cells = np.floor(np.maximum(lb, 0.0) / resolution_m)
    out = (1 + np.minimum(cells, 254)).astype(np.uint8)
    out[occupied] = 0
    return np.asarray(out, dtype=np.uint8)


def enclosed(
    grid: OccupancyGrid, outside: BoolArray | None, homes_m: tuple[tuple[float, float], ...]
) -> BoolArray:
    free = ~grid.occupied
    passable = free.copy()
    if outside is not None:
        passable |= outside
    labels, _ = ndimage.label(passable, _FOUR)
    edge = np.concatenate([labels[0, :], labels[-1, :], labels[:, 0], labels[:, -1]])
    if outside is not None:
        edge = np.concatenate([edge, labels[outside]])
    exterior = np.isin(labels, np.unique(edge[edge > 0]))
    if homes_m:
        parts, _ = ndimage.label(free, _FOUR)
        hx, hy = grid.world_to_cell(*np.asarray(homes_m, dtype=np.float64).T)
        at_home = grid.contains(hx, hy)
        homes = parts[hy[at_home], hx[at_home]]
        exterior &= ~np.isin(parts, homes[homes > 0])
    return free & ~exterior


def lap_parts(
    grid: OccupancyGrid, inside_of: BoolArray, distance_m: float, tolerance_m: float, min_clearance_m: float
) -> BoolArray:
    labels, n = ndimage.label(inside_of, _FOUR)
    d = clearance_m(grid.occupied, grid.resolution_m)
    line = inside_of & (np.abs(d - distance_m) <= tolerance_m) & (d >= min_clearance_m)
    keep = np.zeros(n + 1, dtype=np.bool_)
    for part, box in enumerate(ndimage.find_objects(labels), start=1):
        if box is None:
            continue
        own = line[box] & (labels[box] == part)
        if not own.any():
            continue
        inside = ndimage.binary_fill_holes(own, _EIGHT) & ~own
        if inside.any():
            widest_m = float(ndimage.distance_transform_edt(inside).max()) * grid.resolution_m
            keep[part] = widest_m >= min_clearance_m
    return np.asarray(keep[labels], dtype=np.bool_)


def start_poses(
    grid: OccupancyGrid,
    distance_m: float = 0.75,
    tolerance_m: float = 0.05,
    min_clearance_m: float = 0.4,
    outside: BoolArray | None = None,
    homes_m: tuple[tuple[float, float], ...] = (),
) -> FloatArray:
    """Every candidate start pose (K, 3) of a map with one layer, K possibly 0."""
    d = clearance_m(grid.occupied, grid.resolution_m)
    line = ~grid.occupied & (np.abs(d - distance_m) <= tolerance_m) & (d >= min_clearance_m)
    laps = lap_parts(grid, enclosed(grid, outside, homes_m), distance_m, tolerance_m, min_clearance_m)
    gy, gx = np.gradient(ndimage.gaussian_filter(d, 1.0), grid.resolution_m)
    ok = line & (np.hypot(gx, gy) >= 0.9) & laps
    iy, ix = np.nonzero(ok)
    x, y = grid.cell_to_world(ix, iy)
    away = np.arctan2(gy[iy, ix], gx[iy, ix])
    heading = (away + np.pi / 2.0 + np.pi) % (2 * np.pi) - np.pi
    return np.stack([x, y, heading], axis=1)
