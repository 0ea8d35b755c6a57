"""OccupancyGrid: coordinates, Stage's bitmap placement, the distance field."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.conftest import random_grid
from wallfollow.errors import WallfollowError
from wallfollow.sim.grid import OccupancyGrid


def test_world_cell_round_trips() -> None:
    rng = np.random.default_rng(1)
    grid = random_grid(rng)
    xmin, ymin, xmax, ymax = grid.bounds_m
    x = rng.uniform(xmin, xmax, 1000)
    y = rng.uniform(ymin, ymax, 1000)
    ix, iy = grid.world_to_cell(x, y)
    cx, cy = grid.cell_to_world(ix, iy)
    assert np.all(np.abs(cx - x) <= grid.resolution_m / 2 + 1e-12)
    assert np.all(np.abs(cy - y) <= grid.resolution_m / 2 + 1e-12)
    jx, jy = grid.world_to_cell(*grid.cell_to_world(ix, iy))
    assert np.array_equal(jx, ix) and np.array_equal(jy, iy)


def _png(path: Path, pixels: np.ndarray) -> Path:
    Image.fromarray(pixels.astype(np.uint8), mode="L").save(path)
    return path


def test_bitmap_bounding_box_is_scaled_to_size_and_centred_on_pose(tmp_path: Path) -> None:
    img = np.full((60, 100), 255, dtype=np.uint8)  # white margin all round
    img[10:50, 20:80] = 255
    img[10, 20:80] = img[49, 20:80] = 0  # a 60 x 40 px frame of walls
    img[10:50, 20] = img[10:50, 79] = 0
    img[30, 50] = 100  # dark grey (<= 127) is an obstacle
    img[20, 40] = 128  # light grey is free
    grid = OccupancyGrid.from_bitmap(
        _png(tmp_path / "m.png", img), (6.0, 2.0), (10.0, -3.0, 0.0), False, 0.05
    )
    assert grid.shape == (40, 120)
    assert grid.bounds_m == pytest.approx((7.0, -4.0, 13.0, -2.0))
    # x scaled by 6 m / 60 px = 0.1 m/px (2 cells a pixel), y by 2 m / 40 px = 0.05 m/px.
    assert grid.occupied[:, 0].all() and grid.occupied[:, -1].all()
    assert grid.occupied[0, :].all() and grid.occupied[-1, :].all()
    assert grid.occupied[:, 2].sum() == 2  # only the top and bottom walls in column 2
    ix, iy = grid.world_to_cell(np.array([7.0 + 30.5 * 0.1]), np.array([-4.0 + (49 - 30 + 0.5) * 0.05]))
    assert grid.occupied[iy[0], ix[0]]
    ix, iy = grid.world_to_cell(np.array([7.0 + 20.5 * 0.1]), np.array([-4.0 + (49 - 20 + 0.5) * 0.05]))
    assert not grid.occupied[iy[0], ix[0]]


def test_boundary_adds_walls(tmp_path: Path) -> None:
    img = np.full((20, 20), 255, dtype=np.uint8)
    img[0, 0] = img[19, 19] = 0  # two specks fix the bounding box to the whole image
    plain = OccupancyGrid.from_bitmap(_png(tmp_path / "b.png", img), (2.0, 2.0), (0, 0, 0), False, 0.1)
    walled = OccupancyGrid.from_bitmap(tmp_path / "b.png", (2.0, 2.0), (0, 0, 0), True, 0.1)
    assert plain.occupied.sum() == 2
    assert walled.occupied[0, :].all() and walled.occupied[:, 0].all() and walled.occupied[-1, :].all()
    assert walled.occupied[1:-1, 1:-1].sum() == 0


def test_thin_walls_survive_downsampling(tmp_path: Path) -> None:
    img = np.full((100, 100), 255, dtype=np.uint8)
    img[0, :] = img[-1, :] = img[:, 0] = img[:, -1] = 0
    img[:, 53] = 0  # a one-pixel wall, 0.01 m thick at 0.01 m/px
    grid = OccupancyGrid.from_bitmap(_png(tmp_path / "t.png", img), (1.0, 1.0), (0, 0, 0), False, 0.05)
    assert grid.occupied[:, 10].all()  # 53 px = 0.53 m -> cell 10


def test_quarter_turn_rotates_anticlockwise(tmp_path: Path) -> None:
    img = np.full((10, 20), 255, dtype=np.uint8)
    img[0, 0] = img[9, 19] = 0
    img[0, 19] = 0  # top-right corner marks +x, +y
    grid = OccupancyGrid.from_bitmap(_png(tmp_path / "r.png", img), (2.0, 1.0), (0, 0, 90.0), False, 0.1)
    assert grid.shape == (20, 10)  # now 1 m wide, 2 m tall
    ix, iy = grid.world_to_cell(np.array([-0.45]), np.array([0.95]))  # (+x,+y) turned 90 deg -> (-x,+y)
    assert grid.occupied[iy[0], ix[0]]


def test_bad_bitmaps_raise_project_error(tmp_path: Path) -> None:
    with pytest.raises(WallfollowError, match="not found"):
        OccupancyGrid.from_bitmap(tmp_path / "missing.png", (1.0, 1.0))
    (tmp_path / "junk.png").write_bytes(b"not a png at all")
    with pytest.raises(WallfollowError, match="cannot read"):
        OccupancyGrid.from_bitmap(tmp_path / "junk.png", (1.0, 1.0))
    img = np.zeros((4, 4), dtype=np.uint8)
    with pytest.raises(WallfollowError, match="size"):
        OccupancyGrid.from_bitmap(_png(tmp_path / "z.png", img), (0.0, 1.0))
    with pytest.raises(WallfollowError, match="finite"):
        OccupancyGrid.from_bitmap(tmp_path / "z.png", (1.0, 1.0), (0, math.nan, 0.0))


def test_non_integer_cell_count_is_centred_as_stage_centres_it(tmp_path: Path) -> None:
    """6.27 m at 0.02 m is 313.5 cells: Stage puts the map at -3.135 .. 3.135 m on cells anchored at 0."""
    img = np.full((10, 627), 255, dtype=np.uint8)
    img[:, 0] = img[:, -1] = 0  # one-pixel (0.01 m) walls at both ends
    img[0, :] = img[-1, :] = 0
    grid = OccupancyGrid.from_bitmap(_png(tmp_path / "w.png", img), (6.27, 0.1), (0, 0, 0), False, 0.02)
    assert grid.origin_m == pytest.approx((-3.14, -0.06))
    assert grid.shape == (6, 314)  # y: -0.05 .. 0.05 m on cells -3 .. 2
    ix, _ = grid.world_to_cell(np.array([-3.13, 3.13]), np.array([0.0, 0.0]))
    assert ix.tolist() == [0, 313]  # the end walls fill the cells holding -3.135 and 3.135 m
    assert grid.occupied[3, 0] and grid.occupied[3, -1] and not grid.occupied[3, 1:-1].any()
    np.testing.assert_array_equal(grid.occupied, grid.occupied[:, ::-1])  # symmetric about x = 0


def test_placement_anchors_cells_at_the_world_origin(tmp_path: Path) -> None:
    """A map posed off the cell lattice keeps its cells on it: its walls land where the world says."""
    img = np.full((10, 10), 255, dtype=np.uint8)
    img[:, 0] = 0
    img[0, -1] = img[-1, -1] = 0  # corners fix the bounding box
    grid = OccupancyGrid.from_bitmap(_png(tmp_path / "o.png", img), (1.0, 1.0), (0.03, 0.0, 0.0), False, 0.1)
    assert grid.origin_m[0] == pytest.approx(-0.5)  # the wall at x in [-0.47, -0.37) starts in cell -5
    assert grid.shape == (10, 11)
    assert grid.occupied[:, 0].all() and grid.occupied[:, 1].all()  # [-0.5, -0.4) and [-0.4, -0.3)
    assert not grid.occupied[5, 2:10].any()


def test_any_rotation_turns_the_bitmap_about_its_centre(tmp_path: Path) -> None:
    img = np.full((20, 20), 255, dtype=np.uint8)
    img[0, 0] = img[19, 19] = 0  # the bounding box: the whole image
    img[8:12, 14:20] = 0  # a block on the +x side, 0.6 m x 0.4 m, centred at (0.7, 0) m
    grid = OccupancyGrid.from_bitmap(_png(tmp_path / "t.png", img), (2.0, 2.0), (1.0, 1.0, 30.0), False, 0.02)
    c, s = math.cos(math.radians(30.0)), math.sin(math.radians(30.0))
    centre = (1.0 + 0.7 * c, 1.0 + 0.7 * s)  # the block's centre, turned 30 deg about the map's centre
    ix, iy = grid.world_to_cell(np.array([centre[0]]), np.array([centre[1]]))
    assert grid.occupied[iy[0], ix[0]]
    ix, iy = grid.world_to_cell(np.array([1.0 + 0.7 * c]), np.array([1.0 - 0.7 * s]))  # not turned
    assert not grid.occupied[iy[0], ix[0]]
    assert grid.occupied.sum() * 0.02**2 == pytest.approx(0.6 * 0.4 + 2 * 0.01, rel=0.35)


def test_clearance_lower_bound_is_a_true_bound() -> None:
    rng = np.random.default_rng(2)
    grid = random_grid(rng, 30, 30, 0.05)
    iy, ix = np.nonzero(grid.occupied)
    res = grid.resolution_m
    sq_x0 = grid.origin_m[0] + ix * res
    sq_y0 = grid.origin_m[1] + iy * res
    xmin, ymin, xmax, ymax = grid.bounds_m
    for x, y in zip(rng.uniform(xmin, xmax, 300), rng.uniform(ymin, ymax, 300), strict=True):
        dx = np.maximum(np.maximum(sq_x0 - x, 0.0), x - (sq_x0 + res))
        dy = np.maximum(np.maximum(sq_y0 - y, 0.0), y - (sq_y0 + res))
        exact = float(np.hypot(dx, dy).min())
        cx, cy = grid.world_to_cell(np.array([x]), np.array([y]))
        assert grid.clearance_lb_m[cy[0], cx[0]] <= exact + 1e-12
        assert exact - grid.clearance_lb_m[cy[0], cx[0]] <= 2 * math.sqrt(2) * res + 1e-12


def test_union_places_grids_side_by_side() -> None:
    a = OccupancyGrid(np.ones((10, 10), dtype=np.bool_), 0.1, (0.0, 0.0))
    b = OccupancyGrid(np.ones((10, 10), dtype=np.bool_), 0.1, (2.0, 0.0))
    u = OccupancyGrid.union([a, b])
    assert u.shape == (10, 30)
    assert u.occupied[:, :10].all() and not u.occupied[:, 10:20].any() and u.occupied[:, 20:].all()
