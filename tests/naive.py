"""Plain-Python references the kernels are checked against: slow, short and obviously right."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from wallfollow.sim.grid import OccupancyGrid

FloatArray = NDArray[np.float64]


def obstacle_squares(grid: OccupancyGrid) -> FloatArray:
    """(K, 4) rows of (xmin, ymin, xmax, ymax) [m], one per obstacle cell."""
    iy, ix = np.nonzero(grid.occupied)
    res = grid.resolution_m
    x0 = grid.origin_m[0] + ix * res
    y0 = grid.origin_m[1] + iy * res
    return np.stack([x0, y0, x0 + res, y0 + res], axis=1)


def ray_range(grid: OccupancyGrid, x: float, y: float, angle: float, max_range_m: float) -> float:
    """Distance from (x, y) along ``angle`` to the nearest obstacle square (slab test against every one)."""
    sq = obstacle_squares(grid)
    c, s = math.cos(angle), math.sin(angle)
    best = max_range_m
    for x0, y0, x1, y1 in sq:
        t_near, t_far = -math.inf, math.inf
        for lo, hi, p, d in ((x0, x1, x, c), (y0, y1, y, s)):
            if d == 0.0:
                if not lo <= p <= hi:
                    t_near, t_far = math.inf, -math.inf
                continue
            ta, tb = (lo - p) / d, (hi - p) / d
            t_near, t_far = max(t_near, min(ta, tb)), min(t_far, max(ta, tb))
        if t_near <= t_far and t_far >= 0.0:
            best = min(best, max(t_near, 0.0))
    return best


def polygon_overlaps_grid(
    grid: OccupancyGrid, polygon_m: FloatArray, squares: FloatArray | None = None
) -> bool:
    """Whether a convex polygon (K, 2) [m, world frame] overlaps any obstacle square (separating axes).

    ``squares`` may pass ``obstacle_squares(grid)`` computed once, to check many polygons quickly.
    """
    sq = obstacle_squares(grid) if squares is None else squares
    pmin, pmax = polygon_m.min(axis=0), polygon_m.max(axis=0)
    # The squares' own axes (x and y): bounding boxes must overlap.
    near = sq[(sq[:, 0] <= pmax[0]) & (sq[:, 2] >= pmin[0]) & (sq[:, 1] <= pmax[1]) & (sq[:, 3] >= pmin[1])]
    if near.shape[0] == 0:
        return False
    corners = np.stack(
        [near[:, [0, 1]], near[:, [2, 1]], near[:, [2, 3]], near[:, [0, 3]]], axis=1
    )  # (M, 4, 2)
    edges = np.roll(polygon_m, -1, axis=0) - polygon_m
    normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)  # (K, 2): the polygon's axes
    p = polygon_m @ normals.T  # (K_points, K_axes)
    q = corners @ normals.T  # (M, 4, K_axes)
    separated = (p.max(axis=0) < q.min(axis=1)) | (q.max(axis=1) < p.min(axis=0))  # (M, K_axes)
    return bool((~separated.any(axis=1)).any())


def footprint_at(footprint_m: FloatArray, pose: FloatArray) -> FloatArray:
    """Footprint polygon moved to pose (x, y, theta)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    rot = np.array([[c, -s], [s, c]])
    out: FloatArray = footprint_m @ rot.T + pose[:2]
    return out


def unicycle(pose: FloatArray, v_mps: float, w_radps: float, t_s: float) -> FloatArray:
    """Exact unicycle motion from pose over t_s seconds."""
    x, y, th = pose
    if abs(w_radps) < 1e-12:
        return np.array([x + v_mps * t_s * math.cos(th), y + v_mps * t_s * math.sin(th), th])
    th2 = th + w_radps * t_s
    r = v_mps / w_radps
    return np.array([x + r * (math.sin(th2) - math.sin(th)), y - r * (math.cos(th2) - math.cos(th)), th2])


def overlap_area(polygon: FloatArray, x0: float, y0: float, x1: float, y1: float) -> float:
    """Area of a simple polygon (K, 2) inside the box [x0, x1] x [y0, y1] (Sutherland-Hodgman clipping)."""
    pts = [(float(x), float(y)) for x, y in polygon]
    for axis, bound, keep_above in ((0, x0, True), (0, x1, False), (1, y0, True), (1, y1, False)):
        out: list[tuple[float, float]] = []
        for i, q in enumerate(pts):
            p = pts[i - 1]
            p_in = p[axis] >= bound if keep_above else p[axis] <= bound
            q_in = q[axis] >= bound if keep_above else q[axis] <= bound
            if p_in != q_in:
                t = (bound - p[axis]) / (q[axis] - p[axis])
                out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
            if q_in:
                out.append(q)
        pts = out
        if not pts:
            return 0.0
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    return abs(sum(xs[i - 1] * ys[i] - xs[i] * ys[i - 1] for i in range(len(pts)))) / 2.0


def cells_overlapped(polygon: FloatArray) -> dict[tuple[int, int], float]:
    """Every unit cell (ix, iy) near a polygon [cells] and the area of the polygon inside it."""
    lo = np.floor(polygon.min(axis=0)).astype(int) - 1
    hi = np.ceil(polygon.max(axis=0)).astype(int) + 1
    return {
        (i, j): overlap_area(polygon, i, j, i + 1, j + 1)
        for i in range(lo[0], hi[0] + 1)
        for j in range(lo[1], hi[1] + 1)
    }


def sonar_readings(
    grid: OccupancyGrid, pose: FloatArray, transducers: FloatArray, min_range_m: float, max_range_m: float
) -> FloatArray:
    """Readings [m] of sonar transducers (K, 3) of (x [m], y [m], yaw [rad]) in the robot frame at ``pose``:
    one ray each from the transducer's own position along its heading, ``max(min(hit, max), min)``."""
    x, y, th = (float(v) for v in pose)
    c, s = math.cos(th), math.sin(th)
    out = np.empty(transducers.shape[0])
    for k, (tx, ty, yaw) in enumerate(transducers):
        hit = ray_range(grid, x + tx * c - ty * s, y + tx * s + ty * c, th + yaw, max_range_m)
        out[k] = max(hit, min_range_m)
    return out
