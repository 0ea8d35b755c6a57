"""A map's setup takes shortcuts (one distance transform, the generator's start poses reused, holes by
labelling, a disc proved by one witness, the gradient at the line only): each gives what the plain way
gives (``tests/naive_starts.py``, the code as first written), bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy import ndimage

from tests import naive_starts
from wallfollow.experiments.testset import world_paths
from wallfollow.sim.floorplan import START_DISTANCE_M, generate
from wallfollow.sim.grid import OccupancyGrid, distance_cells
from wallfollow.sim.maps import load_map
from wallfollow.sim.starts import (
    StartSampler,
    _gradient_at,
    _holds_disc,
    _holes,
    _least_passing_square,
)

RES_M = 0.05
_EIGHT = np.ones((3, 3), dtype=np.bool_)


def _same_bytes(a: NDArray[np.generic], b: NDArray[np.generic]) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _random_map(
    rng: np.random.Generator,
) -> tuple[OccupancyGrid, NDArray[np.bool_] | None, tuple[tuple[float, float], ...]]:
    """Walls (a side may be left open), partitions with gaps, blocks; maybe a boundary ring and a home."""
    ny, nx = int(rng.integers(90, 180)), int(rng.integers(90, 220))
    occ = np.zeros((ny, nx), dtype=np.bool_)
    for side in (occ[:2, :], occ[-2:, :], occ[:, :2], occ[:, -2:]):
        side[...] = rng.random() < 0.7
    for _ in range(int(rng.integers(0, 4))):
        if rng.random() < 0.5:
            x = int(rng.integers(10, nx - 10))
            occ[:, x : x + 2] = True
            gap = int(rng.integers(0, ny - 20))
            occ[gap : gap + int(rng.integers(0, 20)), x : x + 2] = False
        else:
            y = int(rng.integers(10, ny - 10))
            occ[y : y + 2, :] = True
            gap = int(rng.integers(0, nx - 20))
            occ[y : y + 2, gap : gap + int(rng.integers(0, 20))] = False
    for _ in range(int(rng.integers(0, 8))):
        y, x = int(rng.integers(0, ny - 4)), int(rng.integers(0, nx - 4))
        occ[y : y + int(rng.integers(2, 25)), x : x + int(rng.integers(2, 25))] = True
    outside = None
    if rng.random() < 0.3:  # a Stage boundary
        outside = np.zeros_like(occ)
        outside[0, :] = outside[-1, :] = outside[:, 0] = outside[:, -1] = True
        occ |= outside
    grid = OccupancyGrid(occ, RES_M, (-nx * RES_M / 2, -ny * RES_M / 2))
    homes: tuple[tuple[float, float], ...] = ()
    if rng.random() < 0.5:
        iy, ix = np.nonzero(~occ)
        k = int(rng.integers(iy.size))
        hx, hy = grid.cell_to_world(ix[k], iy[k])
        homes = ((float(hx), float(hy)),)
    return grid, outside, homes


@pytest.mark.parametrize("seed", range(16))
def test_start_poses_and_fields_are_the_plain_ways_on_random_maps(seed: int) -> None:
    grid, outside, homes = _random_map(np.random.default_rng(seed))
    occ = grid.occupied
    assert _same_bytes(grid.clearance_m, naive_starts.clearance_m(occ, RES_M))
    assert _same_bytes(grid.free_radius, naive_starts.free_radius(occ, RES_M))
    for distance_m, tolerance_m in ((0.75, 0.05), (0.5, 0.1), (1.0, 0.05)):
        s = StartSampler(grid, distance_m, tolerance_m, outside=outside, homes_m=homes)
        assert _same_bytes(s.enclosed, naive_starts.enclosed(grid, outside, homes))
        laps = naive_starts.lap_parts(grid, s.enclosed, distance_m, tolerance_m, 0.4)
        assert _same_bytes(s.lap_parts, laps)
        want = naive_starts.start_poses(grid, distance_m, tolerance_m, 0.4, outside, homes)
        assert _same_bytes(s._poses, want)


@pytest.mark.parametrize("world", ["generated:4", "generated:17", "office", str(world_paths()[3])])
def test_a_loaded_maps_start_poses_are_the_plain_ways(world: str) -> None:
    loaded = load_map(world)
    homes = tuple((r.pose[0], r.pose[1]) for r in loaded.spec.robots)
    want = naive_starts.start_poses(loaded.grid, 0.75, 0.05, 0.4, loaded.outside, homes)
    assert _same_bytes(loaded.start_sampler(0.75, 0.05, where=world).candidates, want)
    assert _same_bytes(loaded.grid.free_radius, naive_starts.free_radius(loaded.grid.occupied, 0.02))


def test_a_generated_map_takes_the_generators_start_poses() -> None:
    plan = generate(np.random.default_rng(5))
    loaded = load_map("generated:5")
    assert plan.starts is not None and loaded.known_starts is not None
    assert loaded.grid is loaded.known_starts.grid  # one grid: its distance field is found once
    same = loaded.start_sampler(START_DISTANCE_M, 0.05, where="generated:5")
    assert same._same is loaded.known_starts
    assert same.candidates is loaded.known_starts.candidates
    other = loaded.start_sampler(0.6, 0.05, where="generated:5")
    assert other._same is None
    home = ((plan.robot_pose[0], plan.robot_pose[1]),)
    assert _same_bytes(other.candidates, naive_starts.start_poses(loaded.grid, 0.6, 0.05, 0.4, None, home))


def test_a_sampler_takes_anothers_results_only_when_they_would_be_its_own() -> None:
    """A room of 8 m x 6 m in the middle of a free 12 m x 10 m map: its outside is no place to start,
    unless a home puts a robot there."""
    occ = np.zeros((200, 240), dtype=np.bool_)
    occ[40:160, 40:200] = True
    occ[42:158, 42:198] = False
    grid = OccupancyGrid(occ, RES_M, (-6.0, -5.0))
    like = StartSampler(grid, 0.75)
    inner = StartSampler(grid, 0.75, homes_m=((0.0, 0.0),), like=like)
    assert inner._same is like  # a home in the room
    assert "enclosed" not in vars(inner)  # taken as like's without a second labelling
    assert np.array_equal(inner.enclosed, like.enclosed)  # and that is what it would have found
    assert _same_bytes(inner.candidates, naive_starts.start_poses(grid, 0.75, 0.05, 0.4, None, ((0.0, 0.0),)))
    twin = OccupancyGrid(occ.copy(), RES_M, (-6.0, -5.0))
    for other in (StartSampler(grid, 0.75, 0.1, like=like), StartSampler(twin, 0.75, like=like)):
        assert other._same is None
    outer = StartSampler(grid, 0.75, homes_m=((-5.5, -4.5),), like=like)
    assert outer._same is None
    want = naive_starts.start_poses(grid, 0.75, 0.05, 0.4, None, ((-5.5, -4.5),))
    assert want.shape[0] > like.count  # starts along the room's outer wall too
    assert _same_bytes(outer.candidates, want)


@pytest.mark.parametrize("p_zero", [0.0005, 0.02, 0.3, 0.8])
def test_distance_cells_is_scipys_transform(p_zero: float) -> None:
    rng = np.random.default_rng(int(p_zero * 1e4))
    for shape in ((1, 9), (9, 1), (40, 70), (257, 131)):
        cells = rng.random(shape) >= p_zero
        cells.flat[int(rng.integers(cells.size))] = False
        assert _same_bytes(distance_cells(cells), ndimage.distance_transform_edt(cells))


def test_holes_are_scipys_filled_holes() -> None:
    rng = np.random.default_rng(3)
    for p in (0.2, 0.45, 0.6, 0.8):
        for shape in ((1, 5), (30, 30), (64, 97)):
            cells = rng.random(shape) < p
            assert _same_bytes(_holes(cells), ndimage.binary_fill_holes(cells, _EIGHT) & ~cells)


def test_a_disc_is_found_as_the_distance_transform_finds_it() -> None:
    rng = np.random.default_rng(4)
    for _ in range(60):
        ny, nx = int(rng.integers(5, 80)), int(rng.integers(5, 80))
        inside = np.zeros((ny, nx), dtype=np.bool_)
        y, x = int(rng.integers(1, ny - 1)), int(rng.integers(1, nx - 1))
        inside[y : y + int(rng.integers(1, ny)), x : x + int(rng.integers(1, nx))] = True
        inside[0, :] = inside[-1, :] = inside[:, 0] = inside[:, -1] = False
        inside &= rng.random(inside.shape) < rng.choice([1.0, 0.999, 0.9])
        if not inside.any():
            continue
        guess = rng.random(inside.shape)
        for radius_m in (0.0, 0.05, 0.1, 0.4, 0.41, 1.0):
            want = float(ndimage.distance_transform_edt(inside).max()) * 0.02 >= radius_m
            assert _holds_disc(inside, radius_m, 0.02, guess) == want


@pytest.mark.parametrize(
    ("radius_m", "res_m"), [(0.4, 0.02), (0.4, 0.05), (0.3, 0.1), (0.0, 0.02), (1e-9, 0.02)]
)
def test_the_least_passing_square_is_the_least(radius_m: float, res_m: float) -> None:
    k = _least_passing_square(radius_m, res_m)
    assert math.sqrt(k) * res_m >= radius_m
    assert k == 0 or not math.sqrt(k - 1) * res_m >= radius_m


def test_the_gradient_at_some_cells_is_numpys() -> None:
    rng = np.random.default_rng(6)
    for shape in ((2, 2), (3, 7), (50, 31)):
        f = rng.normal(size=shape) * 3.0
        gy, gx = (np.asarray(g) for g in np.gradient(f, 0.02))
        iy, ix = np.nonzero(rng.random(shape) < 0.6)
        assert _same_bytes(_gradient_at(f, iy, ix, 0.02, 0), gy[iy, ix])
        assert _same_bytes(_gradient_at(f, iy, ix, 0.02, 1), gx[iy, ix])


def test_a_grid_keeps_its_distance_field_only_while_it_is_among_the_last_asked() -> None:
    """Hundreds of maps set up for one run do not keep 8 bytes a cell each; asked again, the field is the
    same to the bit."""
    grids = [_random_map(np.random.default_rng(seed))[0] for seed in range(6)]
    first = grids[0].clearance_m
    assert grids[0].clearance_m is first  # kept while recent: a map's setup asks several times
    for g in grids[1:]:
        _ = g.clearance_m
    again = grids[0].clearance_m
    assert again is not first
    assert _same_bytes(again, first)
