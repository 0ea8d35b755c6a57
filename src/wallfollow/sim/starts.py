"""Start poses next to a wall: free space at a set distance from a wall, the wall on the robot's left, in a
part of the map that is enclosed and large enough to hold a lap of the wall-following line."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from wallfollow.errors import WallfollowError
from wallfollow.sim.grid import OccupancyGrid, distance_cells

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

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
        like: a sampler on the same layer objects (the map's generator picked its robot's pose with one)
            whose lap parts, line and poses this one takes when its distance, tolerance and clearance
            are the same and its enclosed cells come out the same: they depend on nothing else.
    """

    grid: OccupancyGrid
    distance_m: float = 0.75
    tolerance_m: float = 0.05
    min_clearance_m: float = 0.4
    where: str = "map"
    body_grid: OccupancyGrid | None = None
    outside: BoolArray | None = None
    homes_m: tuple[tuple[float, float], ...] = ()
    like: StartSampler | None = None

    @cached_property
    def _same(self) -> StartSampler | None:
        """``like`` when all but ``where`` and ``homes_m`` is the same, and so are the enclosed cells."""
        o = self.like
        if o is None or o.grid is not self.grid or o.body_grid is not self.body_grid:
            return None
        same_args = (o.distance_m, o.tolerance_m, o.min_clearance_m) == (
            self.distance_m, self.tolerance_m, self.min_clearance_m
        )  # fmt: skip
        if not same_args:
            return None
        return o if self._homes_add_nothing(o) or np.array_equal(o.enclosed, self.enclosed) else None

    def _homes_add_nothing(self, o: StartSampler) -> bool:
        """Whether this sampler's enclosed cells are ``o``'s without computing them: no outside cells, ``o``
        has no homes, and every home of this one on a free cell of the grid lies in ``o``'s enclosed cells
        already (a home frees only its own part, and an enclosed part is free of the outside already). A
        map's generator picks its robot's pose from such a sampler, so its map's own sampler (the pose its
        home) needs no second labelling."""
        if self.outside is not None or o.outside is not None or o.homes_m:
            return False
        hy, hx = self._home_cells
        on_free = ~self.grid.occupied[hy, hx]
        return bool(o.enclosed[hy[on_free], hx[on_free]].all())

    @cached_property
    def _home_cells(self) -> tuple[IntArray, IntArray]:
        """(row, column) of the cells of ``homes_m`` that lie on the grid."""
        hx, hy = self.grid.world_to_cell(*np.asarray(self.homes_m, dtype=np.float64).reshape(-1, 2).T)
        inside = self.grid.contains(hx, hy)
        return hy[inside], hx[inside]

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
        passable = free if self.outside is None else free | self.outside
        labels, n = ndimage.label(passable, _FOUR_CONNECTED)
        reached = np.zeros(n + 1, dtype=np.bool_)  # per part: whether the outside reaches it
        for edge in (labels[0, :], labels[-1, :], labels[:, 0], labels[:, -1]):
            reached[edge] = True
        if self.outside is not None:
            reached[labels[self.outside]] = True
        reached[0] = False
        exterior = np.asarray(reached[labels], dtype=np.bool_)
        if self.homes_m:
            parts, m = (labels, n) if self.outside is None else ndimage.label(free, _FOUR_CONNECTED)
            hy, hx = self._home_cells
            home = np.zeros(m + 1, dtype=np.bool_)
            home[parts[hy, hx]] = True
            home[0] = False
            exterior &= ~home[parts]
        return free & ~exterior

    @cached_property
    def lap_parts(self) -> BoolArray:
        """Enclosed cells in parts whose wall-following line closes into a loop around a disc of radius
        ``min_clearance_m`` or more."""
        if self._same is not None:
            return self._same.lap_parts
        enclosed = self.enclosed
        labels, n = ndimage.label(enclosed, _FOUR_CONNECTED)
        d = self.grid.clearance_m
        # The line the laser's walls draw: what blocks only the body (a step) stalls a lap, not the line.
        line = enclosed & self._near_line & (d >= self.min_clearance_m)
        keep = np.zeros(n + 1, dtype=np.bool_)
        for part, box in enumerate(ndimage.find_objects(labels), start=1):
            if box is None:
                continue
            own = line[box] & (labels[box] == part)
            if not own.any():
                continue
            inside = _holes(own)
            if inside.any():
                keep[part] = _holds_disc(inside, self.min_clearance_m, self.grid.resolution_m, d[box])
        return np.asarray(keep[labels], dtype=np.bool_)

    @cached_property
    def line_cells(self) -> BoolArray:
        """The wall-following line: free cells ``distance_m`` ± ``tolerance_m`` from a wall, body clear."""
        if self._same is not None:
            return self._same.line_cells
        return ~self.obstacles & self._near_line & (self.clearance_m >= self.min_clearance_m)

    @cached_property
    def _near_line(self) -> BoolArray:
        """Cells ``distance_m`` ± ``tolerance_m`` from a wall the laser sees."""
        off = self.grid.clearance_m - self.distance_m
        return np.abs(off, out=off) <= self.tolerance_m

    @property
    def clearance_m(self) -> FloatArray:
        """Distance [m] to the nearest obstacle of either layer."""
        if self.obstacles is self.grid.occupied:
            return self.grid.clearance_m  # the grid's: not kept here as well
        return self._body_clearance_m

    @cached_property
    def _body_clearance_m(self) -> FloatArray:
        return OccupancyGrid(self.obstacles, self.grid.resolution_m, self.grid.origin_m).clearance_m

    @cached_property
    def _poses(self) -> FloatArray:
        """Every candidate pose (K, 3), K possibly 0."""
        if self._same is not None:
            return self._same._poses
        smooth = ndimage.gaussian_filter(self.grid.clearance_m, 1.0)
        iy, ix = np.nonzero(self.line_cells & self.lap_parts)
        gy = _gradient_at(smooth, iy, ix, self.grid.resolution_m, 0)
        gx = _gradient_at(smooth, iy, ix, self.grid.resolution_m, 1)
        clear = np.hypot(gx, gy) >= _MIN_GRADIENT
        iy, ix, gy, gx = iy[clear], ix[clear], gy[clear], gx[clear]
        x, y = self.grid.cell_to_world(ix, iy)
        away = np.arctan2(gy, gx)  # direction away from the wall
        heading = (away + np.pi / 2.0 + np.pi) % (2 * np.pi) - np.pi  # wall at heading + 90 deg
        return np.stack([x, y, heading], axis=1)

    @cached_property
    def candidates(self) -> FloatArray:
        """All candidate poses (K, 3): cell centres (x [m], y [m]) and heading [rad]."""
        if self._poses.shape[0] == 0:
            raise WallfollowError(
                f"no start pose: no free cell lies {self.distance_m} ± {self.tolerance_m} m from a wall in "
                "an enclosed part of the map large enough for a lap of the wall",
                self.where,
            )
        return self._poses

    @property
    def count(self) -> int:
        return int(self.candidates.shape[0])

    def sample(self, rng: np.random.Generator, n: int = 1) -> FloatArray:
        """``n`` start poses (n, 3), drawn uniformly over the candidates from ``rng``."""
        cand = self.candidates
        idx = rng.integers(0, cand.shape[0], size=n)
        return cand[idx].copy()


def _holes(cells: BoolArray) -> BoolArray:
    """Cells not in ``cells`` that no 8-connected path of such cells joins to the array's edge: what
    ``ndimage.binary_fill_holes(cells, 8-connected) & ~cells`` finds, by one labelling instead of a
    dilation repeated until nothing changes."""
    labels, n = ndimage.label(~cells, _EIGHT_CONNECTED)
    hole = np.ones(n + 1, dtype=np.bool_)
    hole[0] = False  # the cells themselves
    hole[labels[0, :]] = hole[labels[-1, :]] = hole[labels[:, 0]] = hole[labels[:, -1]] = False
    return np.asarray(hole[labels], dtype=np.bool_)


def _gradient_at(f: FloatArray, iy: IntArray, ix: IntArray, spacing: float, axis: int) -> FloatArray:
    """``np.gradient(f, spacing)[axis][iy, ix]`` to the bit, found at those cells only: central differences,
    one-sided on the array's edges."""
    i = iy if axis == 0 else ix
    lo, hi = np.maximum(i - 1, 0), np.minimum(i + 1, f.shape[axis] - 1)
    diff = f[hi, ix] - f[lo, ix] if axis == 0 else f[iy, hi] - f[iy, lo]
    return np.asarray(np.where(hi - lo == 2, diff / (2.0 * spacing), diff / spacing), dtype=np.float64)


def _holds_disc(inside: BoolArray, radius_m: float, resolution_m: float, guess: FloatArray) -> bool:
    """Whether ``float(ndimage.distance_transform_edt(inside).max()) * resolution_m >= radius_m``, to the
    bit, mostly without the transform: one cell of ``inside`` (the one of largest ``guess``) whose squared
    distance [cells^2] to every cell of the array outside ``inside`` is at least the least that passes the
    test proves it; else the transform decides."""
    if math.isfinite(radius_m / resolution_m):
        k = _least_passing_square(radius_m, resolution_m)
        iy, ix = np.unravel_index(int(np.argmax(np.where(inside, guess, -np.inf))), inside.shape)
        r = math.isqrt(k - 1) if k > 0 else 0
        y0, x0 = max(int(iy) - r, 0), max(int(ix) - r, 0)
        window = inside[y0 : int(iy) + r + 1, x0 : int(ix) + r + 1]
        dy = np.arange(y0, y0 + window.shape[0]) - int(iy)
        dx = np.arange(x0, x0 + window.shape[1]) - int(ix)
        nearer = dy[:, None] ** 2 + dx[None, :] ** 2 < k  # cells any zero would have to be outside of
        if window[nearer].all():
            return True
    return bool(float(distance_cells(inside).max()) * resolution_m >= radius_m)


def _least_passing_square(radius_m: float, resolution_m: float) -> int:
    """The least whole k with ``math.sqrt(k) * resolution_m >= radius_m`` (the test is monotone in k)."""
    k = max(0, math.floor((radius_m / resolution_m) ** 2) - 2)
    while k > 0 and math.sqrt(k) * resolution_m >= radius_m:
        k -= 1
    while not math.sqrt(k) * resolution_m >= radius_m:
        k += 1
    return k
