"""Rasterising Stage geometry: block polygons and bitmaps onto Stage's cell lattice, against clipping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray

from tests.naive import cells_overlapped
from wallfollow.errors import WallfollowError
from wallfollow.sim.raster import (
    aligned_bitmap,
    bitmap_cells,
    boundary_cells,
    convex_cells,
    lattice,
    pixel_quads,
    polygon_cells,
)

FloatArray = NDArray[np.float64]


def _cells(ix: NDArray[np.int64], iy: NDArray[np.int64]) -> set[tuple[int, int]]:
    return set(zip(ix.tolist(), iy.tolist(), strict=True))


def _random_polygon(rng: np.random.Generator, kind: int) -> FloatArray:
    """Convex (kind 0), star-shaped and concave (1), or convex with vertices on cell edges (2)."""
    k = int(rng.integers(3, 10))
    angles = np.sort(rng.uniform(0.0, 2 * math.pi, k))
    radius = np.full(k, rng.uniform(0.3, 3.0)) if kind != 1 else rng.uniform(0.1, 3.0, k)
    centre = rng.uniform(-5.0, 5.0, 2)
    poly = np.stack([centre[0] + radius * np.cos(angles), centre[1] + radius * np.sin(angles)], axis=1)
    if kind == 2:
        poly = np.round(poly * 2.0) / 2.0
        x, y = poly[:, 0], poly[:, 1]
        area = abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))) / 2.0
        if len(np.unique(poly, axis=0)) != len(poly) or area < 0.25:
            poly = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.5], [0.5, 2.0]]) + np.round(centre)
    return poly


@pytest.mark.parametrize("kind", [0, 1, 2])
def test_polygon_cells_are_the_cells_it_overlaps_with_positive_area(kind: int) -> None:
    rng = np.random.default_rng(100 + kind)
    for _ in range(60):
        poly = _random_polygon(rng, kind)
        scale = float(rng.choice([1.0, 0.05, 0.02]))
        got = _cells(*polygon_cells(poly * scale, scale))
        for cell, area in cells_overlapped(poly).items():
            if area > 1e-7:
                assert cell in got, (poly.tolist(), cell, area)
            elif area == 0.0:
                assert cell not in got, (poly.tolist(), cell)


def test_a_face_on_a_cell_edge_does_not_take_in_the_neighbour() -> None:
    square = np.array([[1.0, 1.0], [3.0, 1.0], [3.0, 2.0], [1.0, 2.0]])
    assert _cells(*polygon_cells(square, 1.0)) == {(1, 1), (2, 1)}
    assert _cells(*polygon_cells(square[::-1] * 0.02, 0.02)) == {(1, 1), (2, 1)}  # either winding


def test_a_polygon_without_area_marks_the_cells_it_touches() -> None:
    segment = np.array([[0.5, 0.5], [3.5, 0.5]])
    assert _cells(*polygon_cells(segment, 1.0)) == {(0, 0), (1, 0), (2, 0), (3, 0)}
    on_edge = np.array([[1.0, 2.0], [1.0, 4.0], [1.0, 3.0]])  # collinear, on the line x = 1
    assert _cells(*polygon_cells(on_edge, 1.0)) == {(i, j) for i in (0, 1) for j in (1, 2, 3, 4)}
    assert _cells(*polygon_cells(np.array([[2.5, 2.5]]), 1.0)) == {(2, 2)}
    with pytest.raises(WallfollowError, match="non-finite"):
        polygon_cells(np.array([[0.0, 0.0], [math.inf, 1.0], [1.0, 1.0]]), 1.0)


def test_the_lattice_is_anchored_at_the_world_origin() -> None:
    cell, offset_m = lattice(-3.135, 0.02)
    assert cell == -157
    assert offset_m == pytest.approx(0.005)
    assert lattice(-10.0, 0.02) == (-500, 0.0)  # on a cell edge: no offset at all
    assert lattice(0.3, 0.1) == (3, 0.0)


def test_rotated_pixel_path_equals_summed_area_path_when_not_turned() -> None:
    """The per-pixel path (for any turn) and the summed-area path (quarter turns) agree exactly at 0 deg."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        obstacle = rng.random((int(rng.integers(3, 25)), int(rng.integers(3, 25)))) < 0.3
        obstacle[0, 0] = obstacle[-1, -1] = True
        size = (float(rng.uniform(0.2, 2.0)), float(rng.uniform(0.2, 2.0)))
        centre = (float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)))
        res = float(rng.choice([0.02, 0.05, 0.1]))
        box = (centre[0] - size[0] / 2, centre[1] - size[1] / 2, size[0], size[1])
        patch = aligned_bitmap(obstacle, box, res)
        jy, jx = np.nonzero(patch.cells)
        summed = {(int(i) + patch.i0, int(j) + patch.j0) for i, j in zip(jx, jy, strict=True)}
        per_pixel = _cells(*convex_cells(pixel_quads(obstacle, size, centre, 0.0) / res))
        assert summed == per_pixel


def test_quarter_turns_agree_with_turning_every_pixel() -> None:
    rng = np.random.default_rng(8)
    obstacle = rng.random((12, 17)) < 0.4
    obstacle[0, 0] = obstacle[-1, -1] = True
    for yaw in (90.0, 180.0, -90.0, 270.0):
        fast = bitmap_cells(obstacle, (1.7, 1.2), (0.31, -0.57), yaw, 0.05)
        frame = fast.bounds()
        assert frame is not None
        fast_cells = {
            (int(i) + frame[0], int(j) + frame[1])
            for j, i in zip(*np.nonzero(fast.paint(frame)), strict=True)
        }
        turned = _cells(*convex_cells(pixel_quads(obstacle, (1.7, 1.2), (0.31, -0.57), yaw) / 0.05))
        assert fast_cells == turned, yaw


def test_boundary_fills_the_outermost_cells_of_the_box() -> None:
    walls = boundary_cells((100, 200), (4.0, 2.0), (0.0, 0.0), 0.0, 0.1)
    frame = walls.bounds()
    assert frame == (-20, -10, 20, 10)
    cells = walls.paint(frame)
    assert cells[0, :].all() and cells[-1, :].all() and cells[:, 0].all() and cells[:, -1].all()
    assert not cells[1:-1, 1:-1].any()
