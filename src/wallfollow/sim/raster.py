"""Rasterising Stage geometry onto the world's cell lattice: bitmaps, block polygons, thin boundaries.

The lattice is Stage's: cell (i, j) covers x in [i*res, (i+1)*res) and y in [j*res, (j+1)*res), anchored at
the world origin, so a map whose size is not a whole number of cells lands where Stage puts it (a 6.27 m map
centred on 0 spans -3.135 .. 3.135 m, not a stretched -3.14 .. 3.14 m). A cell is an obstacle when any
obstacle (a bitmap pixel scaled to the model's size, or a block polygon) overlaps it with positive area, so
thin walls survive and a face lying exactly on a cell edge does not take in the neighbouring cell. A
polygon with no area (a line, a point) marks every cell it touches.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from wallfollow.errors import WallfollowError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

OBSTACLE_MAX_LEVEL = 127  # a pixel whose first channel is <= this is an obstacle (Stage's rule)
_EDGE_TOLERANCE = 1e-9  # [pixels or cells] so that a cell exactly on an edge does not take in its neighbour
_LATTICE_SNAP = 1e-9  # [cells] a box edge this close to a cell edge is on it
_CHUNK = 200_000  # polygons rasterised per vectorised batch
# Limits, checked before anything is allocated. A grid's distance fields take ~40 bytes a cell: a 1200 x 600 m
# floor at 0.1 m (72 million cells) loads in about a minute and 3.7 GB; 200 million took 10 GB.
MAX_MAP_CELLS = 100_000_000
MAX_BITMAP_PIXELS = 89_478_485  # Pillow's decompression-bomb threshold (Image.MAX_IMAGE_PIXELS)
MAX_COARSE_RESOLUTION_M = 0.25  # the coarsest cells worth suggesting (maps.MAX_RESOLUTION_M)


def check_cells(
    nx_cells: float, ny_cells: float, resolution_m: float | None = None, what: str = "the map"
) -> None:
    """Refuse a raster of more than ``MAX_MAP_CELLS`` cells (or a non-finite count) before allocating it,
    saying what to change."""
    cells = nx_cells * ny_cells
    if math.isfinite(cells) and cells <= MAX_MAP_CELLS:
        return
    res = math.nan if resolution_m is None else resolution_m
    area_m2 = cells * res**2
    coarsest = math.sqrt(area_m2 / MAX_MAP_CELLS) if math.isfinite(area_m2) else math.inf
    if resolution_m is None:
        fix = "use a coarser resolution or check the sizes and poses of the models"
    elif coarsest <= MAX_COARSE_RESOLUTION_M:
        fix = (
            f"use a coarser resolution (at least {math.ceil(coarsest * 1000) / 1000:g} m: --resolution, the "
            "stage's resolution_m, or the world file's resolution) or a smaller size"
        )
    else:
        fix = (
            f"even {MAX_COARSE_RESOLUTION_M:g} m cells are too many: check the sizes and poses of the models"
        )
    raise WallfollowError(
        f"{what} would have {_count(cells)} cells ({_count(nx_cells)} x {_count(ny_cells)}"
        f"{'' if resolution_m is None else f' at {resolution_m:g} m'}), more than the limit of "
        f"{MAX_MAP_CELLS:,}; {fix}"
    )


def _count(n: float) -> str:
    return f"{n:,.0f}" if n < 1e15 else f"{n:.3g}"


@dataclass(frozen=True)
class Patch:
    """Cells of one rasterised thing: ``cells[j, i]`` is world cell (i0 + i, j0 + j), row 0 lowest y."""

    i0: int
    j0: int
    cells: BoolArray


def load_obstacle_pixels(bitmap: Path, where: str | None) -> BoolArray:
    """Obstacle mask of a bitmap, image orientation (row 0 at the top); its size is checked first."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            opened = Image.open(bitmap)
        with opened as img:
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


def crop_to_obstacles(obstacle: BoolArray) -> BoolArray:
    """The bounding box of the obstacle pixels (Stage scales that box, not the image, to the size)."""
    rows = np.flatnonzero(obstacle.any(axis=1))
    cols = np.flatnonzero(obstacle.any(axis=0))
    if not rows.size:
        return obstacle
    return obstacle[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]


def lattice(edge_m: float, res: float) -> tuple[int, float]:
    """The cell holding a box's low edge and how far [m] into it the edge lies (0 when on a cell edge)."""
    q = edge_m / res
    k = round(q)
    if abs(q - k) <= _LATTICE_SNAP:
        return int(k), 0.0
    k = math.floor(q)
    return int(k), edge_m - k * res


def aligned_bitmap(obstacle: BoolArray, box_m: tuple[float, float, float, float], res: float) -> Patch:
    """Cells that obstacle pixels overlap, for an image (row 0 at the top) stretched over the axis-aligned
    ``box_m`` = (x_left, y_bottom, width, height) [m]."""
    x_left, y_bottom, width_m, height_m = box_m
    i0, off_x = lattice(x_left, res)
    j0, off_y = lattice(y_bottom, res)
    check_cells(width_m / res, height_m / res, res, "a bitmap")
    nx = max(1, int(math.ceil((off_x + width_m) / res - 1e-6)))
    ny = max(1, int(math.ceil((off_y + height_m) / res - 1e-6)))
    height_px, width_px = obstacle.shape
    px_per_m_x = width_px / width_m
    px_per_m_y = height_px / height_m
    # Summed-area table: obstacle pixels in any rectangle in O(1).
    table = np.zeros((height_px + 1, width_px + 1), dtype=np.int64)
    table[1:, 1:] = np.cumsum(np.cumsum(obstacle, axis=0), axis=1)
    edges_x = (np.arange(nx + 1) * res - off_x) * px_per_m_x
    col_lo = np.clip(np.floor(edges_x[:-1] + _EDGE_TOLERANCE), 0, width_px).astype(np.int64)
    col_hi = np.clip(np.ceil(edges_x[1:] - _EDGE_TOLERANCE), 0, width_px).astype(np.int64)
    edges_y = (np.arange(ny + 1) * res - off_y) * px_per_m_y  # from the bottom of the image
    row_lo = np.clip(np.floor(height_px - edges_y[1:] + _EDGE_TOLERANCE), 0, height_px).astype(np.int64)
    row_hi = np.clip(np.ceil(height_px - edges_y[:-1] - _EDGE_TOLERANCE), 0, height_px).astype(np.int64)
    col_hi = np.maximum(col_hi, np.minimum(col_lo + 1, width_px))
    row_hi = np.maximum(row_hi, np.minimum(row_lo + 1, height_px))
    r0, r1 = row_lo[:, None], row_hi[:, None]
    c0, c1 = col_lo[None, :], col_hi[None, :]
    counts = table[r1, c1] - table[r0, c1] - table[r1, c0] + table[r0, c0]
    return Patch(i0, j0, np.asarray(counts > 0))


def pixel_quads(
    obstacle: BoolArray, size_m: tuple[float, float], centre_m: tuple[float, float], yaw_deg: float
) -> FloatArray:
    """Corners (P, 4, 2) [m] of every obstacle pixel of an image stretched to ``size_m``, centred on
    ``centre_m`` and turned by ``yaw_deg``."""
    height_px, width_px = obstacle.shape
    rows, cols = np.nonzero(obstacle)
    kx, ky = size_m[0] / width_px, size_m[1] / height_px
    x0 = cols * kx - size_m[0] / 2.0
    y0 = (height_px - 1 - rows) * ky - size_m[1] / 2.0
    corners = np.stack(
        [
            np.stack([x0, y0], 1),
            np.stack([x0 + kx, y0], 1),
            np.stack([x0 + kx, y0 + ky], 1),
            np.stack([x0, y0 + ky], 1),
        ],
        axis=1,
    )
    return transform(corners, centre_m, yaw_deg)


def transform(points: FloatArray, centre_m: tuple[float, float], yaw_deg: float) -> FloatArray:
    """Points [m] turned by ``yaw_deg`` about the origin, then moved to ``centre_m``."""
    rad = math.radians(yaw_deg)
    c, s = math.cos(rad), math.sin(rad)
    x = centre_m[0] + c * points[..., 0] - s * points[..., 1]
    y = centre_m[1] + s * points[..., 0] + c * points[..., 1]
    return np.stack([x, y], axis=-1)


def polygon_cells(points_m: FloatArray, res: float) -> tuple[IntArray, IntArray]:
    """Cells (ix, iy) a polygon [m] (any vertex order, convex or not) overlaps with positive area; a
    polygon of no area marks the cells its outline touches."""
    pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 2) / res
    if not np.isfinite(pts).all():
        raise WallfollowError("a block has a non-finite point")
    extent = pts.max(axis=0) - pts.min(axis=0) + 2.0
    check_cells(float(extent[0]), float(extent[1]), res, "a block")
    repeated = np.all(pts == np.roll(pts, -1, axis=0), axis=1)
    if repeated.all():
        pts = pts[:1]
    else:
        pts = pts[~repeated]  # a point written twice in a row is one vertex
    if pts.shape[0] >= 3 and abs(_area(pts)) > _EDGE_TOLERANCE:
        if _is_convex(pts):
            return convex_cells(pts[None, :, :])
        return _union(_centre_cells(pts), _edge_cells(pts, closed=False))
    return _edge_cells(pts, closed=True)


def convex_cells(polys: FloatArray) -> tuple[IntArray, IntArray]:
    """Cells (ix, iy) that convex polygons (P, k, 2) [cells] overlap with positive area, all together."""
    out_x: list[IntArray] = []
    out_y: list[IntArray] = []
    for start in range(0, polys.shape[0], _CHUNK):
        ix, iy = _convex_batch(polys[start : start + _CHUNK])
        out_x.append(ix)
        out_y.append(iy)
    return np.concatenate(out_x), np.concatenate(out_y)


def _convex_batch(polys: FloatArray) -> tuple[IntArray, IntArray]:
    """Row by row: a convex polygon's part in the row strip is one interval of x, its edges' extent."""
    eps = _EDGE_TOLERANCE
    y_lo = np.floor(polys[:, :, 1].min(axis=1) + eps).astype(np.int64)
    y_hi = np.ceil(polys[:, :, 1].max(axis=1) - eps).astype(np.int64) - 1
    n_rows = int(max(1, (y_hi - y_lo).max() + 1))
    rows = y_lo[:, None] + np.arange(n_rows)[None, :]  # (P, R)
    a = polys
    b = np.roll(polys, -1, axis=1)
    lo, hi, ok = _edge_row_extents(a[:, :, None, :], b[:, :, None, :], rows[:, None, :])  # (P, k, R)
    lo = np.where(ok, lo, np.inf).min(axis=1)
    hi = np.where(ok, hi, -np.inf).max(axis=1)
    valid = (rows <= y_hi[:, None]) & np.isfinite(lo)
    return _spans(rows[valid], lo[valid], hi[valid], closed=False)


def _edge_row_extents(
    a: FloatArray, b: FloatArray, rows: IntArray
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """For segments a-b and row strips [j, j+1]: the x extent of each segment's part in each strip."""
    ax, ay, bx, by = a[..., 0], a[..., 1], b[..., 0], b[..., 1]
    dy = by - ay
    flat = dy == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        t_a = np.where(flat, 0.0, (rows - ay) / dy)
        t_b = np.where(flat, 1.0, (rows + 1 - ay) / dy)
    t_lo, t_hi = np.minimum(t_a, t_b), np.maximum(t_a, t_b)
    ok = np.where(flat, (rows <= ay) & (ay <= rows + 1), (t_lo <= 1.0) & (t_hi >= 0.0))
    t0, t1 = np.clip(t_lo, 0.0, 1.0), np.clip(t_hi, 0.0, 1.0)
    x0 = ax + t0 * (bx - ax)
    x1 = ax + t1 * (bx - ax)
    return np.minimum(x0, x1), np.maximum(x0, x1), ok


def _spans(rows: IntArray, lo: FloatArray, hi: FloatArray, closed: bool) -> tuple[IntArray, IntArray]:
    """Cells of each row whose open interior meets (or, ``closed``, whose square touches) [lo, hi]."""
    eps = _EDGE_TOLERANCE
    if closed:
        first = np.ceil(lo - eps).astype(np.int64) - 1
        last = np.floor(hi + eps).astype(np.int64)
    else:
        first = np.floor(lo + eps).astype(np.int64)
        last = np.ceil(hi - eps).astype(np.int64) - 1
    counts = np.maximum(last - first + 1, 0)
    total = int(counts.sum())
    iy = np.repeat(rows, counts)
    offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    ix = np.repeat(first, counts) + offsets
    return ix.astype(np.int64), iy.astype(np.int64)


def _edge_cells(pts: FloatArray, closed: bool) -> tuple[IntArray, IntArray]:
    """Cells the polygon's edges cross (open interiors), or touch (``closed``): a supercover."""
    a = pts
    b = np.roll(pts, -1, axis=0) if pts.shape[0] > 1 else pts
    eps = _EDGE_TOLERANCE
    rows = np.arange(int(np.floor(pts[:, 1].min())) - 1, int(np.ceil(pts[:, 1].max())) + 1)
    lo, hi, ok = _edge_row_extents(a[:, None, :], b[:, None, :], rows[None, :])  # (E, R)
    y_min = np.minimum(a[:, 1], b[:, 1])[:, None]
    y_max = np.maximum(a[:, 1], b[:, 1])[:, None]
    if closed:
        inside = (y_min <= rows + 1 + eps) & (y_max >= rows - eps)
    else:
        inside = (y_min < rows + 1 - eps) & (y_max > rows + eps)
    keep = ok & inside
    grid_rows = np.broadcast_to(rows[None, :], keep.shape)
    return _spans(grid_rows[keep], lo[keep], hi[keep], closed)


def _centre_cells(pts: FloatArray) -> tuple[IntArray, IntArray]:
    """Cells whose centre lies inside the polygon (even-odd rule), row by row."""
    rows = np.arange(int(np.floor(pts[:, 1].min())), int(np.ceil(pts[:, 1].max())) + 1)
    yc = rows + 0.5
    a, b = pts, np.roll(pts, -1, axis=0)
    ay, by = a[:, 1][None, :], b[:, 1][None, :]
    crosses = (ay <= yc[:, None]) != (by <= yc[:, None])  # (R, E)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = a[:, 0][None, :] + (yc[:, None] - ay) * (b[:, 0] - a[:, 0])[None, :] / (by - ay)
    x = np.sort(np.where(crosses, x, np.inf), axis=1)
    n_pairs = x.shape[1] // 2
    starts, ends = x[:, 0 : 2 * n_pairs : 2], x[:, 1 : 2 * n_pairs : 2]
    keep = np.isfinite(starts) & np.isfinite(ends)
    grid_rows = np.broadcast_to(rows[:, None], keep.shape)
    first = np.ceil(starts[keep] - 0.5).astype(np.int64)
    last = np.floor(ends[keep] - 0.5).astype(np.int64)
    counts = np.maximum(last - first + 1, 0)
    iy = np.repeat(grid_rows[keep], counts)
    offsets = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    return (np.repeat(first, counts) + offsets).astype(np.int64), iy.astype(np.int64)


def _union(*cells: tuple[IntArray, IntArray]) -> tuple[IntArray, IntArray]:
    return np.concatenate([c[0] for c in cells]), np.concatenate([c[1] for c in cells])


def _area(pts: FloatArray) -> float:
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _is_convex(pts: FloatArray) -> bool:
    """Every turn has the same sign (collinear runs allowed) and the boundary winds once."""
    d = np.roll(pts, -1, axis=0) - pts
    cross = d[:, 0] * np.roll(d[:, 1], -1) - d[:, 1] * np.roll(d[:, 0], -1)
    scale = float(np.abs(d).max()) ** 2
    nonzero = cross[np.abs(cross) > 1e-12 * scale]
    if nonzero.size and not ((nonzero > 0).all() or (nonzero < 0).all()):
        return False
    angles = np.arctan2(d[:, 1], d[:, 0])
    turn = np.remainder(np.roll(angles, -1) - angles + np.pi, 2 * np.pi) - np.pi
    return bool(abs(abs(float(turn.sum())) - 2 * np.pi) < 1e-6)


@dataclass
class CellSet:
    """Obstacle cells gathered from many rasterised things, on the world lattice."""

    patches: list[Patch] = field(default_factory=list)

    def add_patch(self, patch: Patch) -> None:
        if patch.cells.any():
            self.patches.append(patch)

    def add_cells(self, ix: IntArray, iy: IntArray) -> None:
        if ix.size == 0:
            return
        i0, j0 = int(ix.min()), int(iy.min())
        cells = np.zeros((int(iy.max()) - j0 + 1, int(ix.max()) - i0 + 1), dtype=np.bool_)
        cells[iy - j0, ix - i0] = True
        self.patches.append(Patch(i0, j0, cells))

    def bounds(self) -> tuple[int, int, int, int] | None:
        """(i_min, j_min, i_end, j_end) of all patches (ends exclusive), None when empty."""
        if not self.patches:
            return None
        return (
            min(p.i0 for p in self.patches),
            min(p.j0 for p in self.patches),
            max(p.i0 + p.cells.shape[1] for p in self.patches),
            max(p.j0 + p.cells.shape[0] for p in self.patches),
        )

    def paint(self, frame: tuple[int, int, int, int]) -> BoolArray:
        """All patches in one array covering ``frame`` (as :meth:`bounds` gives it)."""
        i0, j0, i1, j1 = frame
        check_cells(i1 - i0, j1 - j0)
        out = np.zeros((j1 - j0, i1 - i0), dtype=np.bool_)
        for p in self.patches:
            ny, nx = p.cells.shape
            out[p.j0 - j0 : p.j0 - j0 + ny, p.i0 - i0 : p.i0 - i0 + nx] |= p.cells
        return out


def union_bounds(*bounds: tuple[int, int, int, int] | None) -> tuple[int, int, int, int] | None:
    """The smallest frame holding all the given ones."""
    present = [b for b in bounds if b is not None]
    if not present:
        return None
    return (
        min(b[0] for b in present),
        min(b[1] for b in present),
        max(b[2] for b in present),
        max(b[3] for b in present),
    )


def bitmap_cells(
    obstacle: BoolArray,
    size_m: tuple[float, float],
    centre_m: tuple[float, float],
    yaw_deg: float,
    res: float,
) -> CellSet:
    """Cells of a bitmap's obstacle pixels (image cropped to them, row 0 at the top) stretched to
    ``size_m``, centred on ``centre_m`` and turned by ``yaw_deg``: exact summed-area counts when the turn is
    a multiple of 90 degrees, pixel by pixel as rotated quadrilaterals otherwise."""
    out = CellSet()
    turns = yaw_deg / 90.0
    if abs(turns - round(turns)) <= 1e-9:
        k = int(round(turns)) % 4
        turned = np.rot90(obstacle, k)  # row 0 at the top: rot90 turns the picture anticlockwise
        width_m, height_m = (size_m[1], size_m[0]) if k % 2 else size_m
        box = (centre_m[0] - width_m / 2.0, centre_m[1] - height_m / 2.0, width_m, height_m)
        out.add_patch(aligned_bitmap(np.ascontiguousarray(turned), box, res))
        return out
    side = math.hypot(size_m[0], size_m[1]) / res
    check_cells(side, side, res, "a bitmap")
    ix, iy = convex_cells(pixel_quads(obstacle, size_m, centre_m, yaw_deg) / res)
    out.add_cells(ix, iy)
    return out


def boundary_cells(
    pixels: tuple[int, int],
    size_m: tuple[float, float],
    centre_m: tuple[float, float],
    yaw_deg: float,
    res: float,
) -> CellSet:
    """Stage's ``boundary 1`` for a bitmap of ``pixels`` (rows, cols): four rectangles 0.01 pixel wide along
    the edges of its box, which fill the outermost cells."""
    sx, sy = size_m[0] / 2.0, size_m[1] / 2.0
    ex = 0.01 * size_m[0] / pixels[1]
    ey = 0.01 * size_m[1] / pixels[0]
    rects = (
        (-sx, -sy, -sx + ex, sy),
        (-sx, -sy, sx, -sy + ey),
        (-sx, sy - ey, sx, sy),
        (sx - ex, -sy, sx, sy),
    )
    out = CellSet()
    for a, b, c, d in rects:
        corners = transform(np.array([[a, b], [c, b], [c, d], [a, d]]), centre_m, yaw_deg)
        out.add_cells(*polygon_cells(corners, res))
    return out
