"""Maps end to end: Stage's own worlds and the built-in ones load, the fast state path equals the full
scan discretised, and start poses lie next to a wall on the robot's left."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image
from scipy import ndimage

from tests.conftest import STAGE_WORLDS
from wallfollow.errors import WallfollowError
from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.laser import RangeRegions
from wallfollow.sim.maps import BUILTIN_WORLDS, LoadedMap, load_map
from wallfollow.sim.starts import StartSampler
from wallfollow.sim.world import World

FloatArray = NDArray[np.float64]

STAGE_FILES = sorted(p.name for p in STAGE_WORLDS.glob("*.world"))
REGIONS = RangeRegions((-45.0, -15.0, 15.0, 75.0, 135.0), 0.5, 1.0)
BUILTIN_SIZES_M = {"small_room": (6.0, 4.0), "office": (20.0, 14.0), "hospital": (40.0, 18.0)}


def _any_free_poses(grid: OccupancyGrid, rng: np.random.Generator, n: int) -> FloatArray:
    """Uniform points in any free cell (walls may be right next to the laser), uniform headings."""
    iy, ix = np.nonzero(~grid.occupied)
    pick = rng.integers(0, iy.size, size=n)
    x = grid.origin_m[0] + (ix[pick] + rng.random(n)) * grid.resolution_m
    y = grid.origin_m[1] + (iy[pick] + rng.random(n)) * grid.resolution_m
    return np.stack([x, y, rng.uniform(-math.pi, math.pi, n)], axis=1)


def _write_world(tmp_path: Path, pixels: NDArray[np.uint8], size_m: tuple[float, float]) -> Path:
    """A world file with one floorplan drawn from ``pixels`` (0 obstacle, 255 free)."""
    Image.fromarray(pixels, mode="L").save(tmp_path / "map.png")
    world = tmp_path / "test.world"
    world.write_text(
        f'floorplan\n(\n  bitmap "map.png"\n  size [ {size_m[0]} {size_m[1]} 0.5 ]\n  pose [ 0 0 0 0 ]\n)\n',
        encoding="utf-8",
    )
    return world


# ---------------------------------------------------------------------------------------------------------
# Stage's own worlds


@pytest.mark.parametrize("filename", STAGE_FILES)
def test_stage_world_loads(stage_worlds: Path, filename: str) -> None:
    loaded = load_map(stage_worlds / filename)
    assert loaded.grid.occupied.any()
    assert not loaded.grid.occupied.all()
    assert all(isinstance(w, str) and w for w in loaded.warnings)


def test_stage_worlds_found(stage_worlds: Path) -> None:
    assert {"everything.world", "simple.world", "autolab.world"} <= set(STAGE_FILES)


def test_everything_world_map_centred_on_its_pose(stage_worlds: Path) -> None:
    loaded = load_map(stage_worlds / "everything.world")
    res = loaded.grid.resolution_m
    assert loaded.grid.size_m == pytest.approx((40.0, 18.0), abs=res)
    assert loaded.grid.bounds_m == pytest.approx((-20.0, -9.0, 20.0, 9.0), abs=res)
    (fp,) = loaded.spec.floorplans
    xmin, ymin, xmax, ymax = loaded.grid.bounds_m
    assert ((xmin + xmax) / 2, (ymin + ymax) / 2) == pytest.approx(fp.pose[:2], abs=res)
    assert len(loaded.spec.robots) >= 2


def test_simple_world_is_16_by_16(stage_worlds: Path) -> None:
    loaded = load_map(stage_worlds / "simple.world")
    assert loaded.grid.size_m == pytest.approx((16.0, 16.0), abs=loaded.grid.resolution_m)


def test_autolab_world_has_boundary_walls(stage_worlds: Path) -> None:
    loaded = load_map(stage_worlds / "autolab.world")
    occ = loaded.grid.occupied
    assert loaded.grid.size_m == pytest.approx((20.0, 20.0), abs=loaded.grid.resolution_m)
    assert occ[0, :].all() and occ[-1, :].all() and occ[:, 0].all() and occ[:, -1].all()


def test_obstacle_return_zero_is_noted_and_stays_solid_by_default(stage_worlds: Path) -> None:
    path = stage_worlds / "simple.world"
    solid = load_map(path)
    assert not all(fp.obstacle_return for fp in solid.spec.floorplans)
    assert any("obstacle_return 0" in n for n in solid.notes)
    assert solid.collisions
    assert (solid.body.occupied >= solid.grid.occupied).all()  # the walls, and r1's body besides
    stage4 = load_map(path, stage4_obstacle_return=True)
    walls = solid.grid.occupied & ~load_map(path).body.occupied  # none: the walls are solid by default
    assert not walls.any()
    assert not (stage4.body.occupied & solid.grid.occupied & ~_near_r1(stage4)).any()  # through walls...
    assert np.array_equal(stage4.grid.occupied, solid.grid.occupied)  # ...which lasers still see
    assert stage4.collisions  # and r1, the world's second robot, still stops the simulated one


def _near_r1(loaded: LoadedMap) -> NDArray[np.bool_]:
    """Cells within 0.5 m of the simple world's second robot (its body and laser box)."""
    x, y = loaded.grid.cell_to_world(
        *np.meshgrid(np.arange(loaded.grid.shape[1]), np.arange(loaded.grid.shape[0]))
    )
    return np.asarray(np.hypot(x + 3.946, y + 6.947) < 0.5)


# ---------------------------------------------------------------------------------------------------------
# Built-in worlds


@pytest.mark.parametrize("name", BUILTIN_WORLDS)
def test_builtin_world_size_and_start_pose_free(name: str) -> None:
    loaded = load_map(name)
    assert loaded.grid.size_m == pytest.approx(BUILTIN_SIZES_M[name], abs=loaded.grid.resolution_m)
    assert loaded.collisions
    (robot,) = loaded.spec.robots
    x_m, y_m, theta_deg = robot.pose
    assert loaded.grid.is_free(np.array([x_m]), np.array([y_m]))[0]
    pose = np.array([[x_m, y_m, math.radians(theta_deg)]])
    assert not World(loaded.grid).collides(pose)[0]


def test_fast_state_path_equals_discretised_full_scan() -> None:
    """12,000 poses: anywhere free (LOW readings included) and start poses next to walls."""
    rng = np.random.default_rng(20240611)
    n_each = 2000
    seen = np.zeros(3, dtype=np.int64)
    total = 0
    for name in BUILTIN_WORLDS:
        grid = load_map(name).grid
        for poses in (_any_free_poses(grid, rng, n_each), StartSampler(grid).sample(rng, n_each)):
            world = World(grid, n_robots=poses.shape[0])
            world.set_poses(poses)
            fast = world.classify(REGIONS)
            full = REGIONS.classify_ranges(world.scan(), world.laser.bearings_deg)
            np.testing.assert_array_equal(fast, full, err_msg=name)
            seen += np.bincount(full.ravel(), minlength=3)
            total += poses.shape[0]
    assert total >= 10_000
    assert (seen > 100).all(), seen  # every class occurs often: the comparison is not vacuous


# ---------------------------------------------------------------------------------------------------------
# Start poses


@pytest.mark.parametrize("name", BUILTIN_WORLDS)
def test_start_poses_next_to_a_wall_on_the_left(name: str) -> None:
    grid = load_map(name).grid
    sampler = StartSampler(grid)
    poses = sampler.sample(np.random.default_rng(1), 2000)
    ix, iy = grid.world_to_cell(poses[:, 0], poses[:, 1])
    assert grid.is_free(poses[:, 0], poses[:, 1]).all()
    assert np.abs(grid.clearance_m[iy, ix] - 0.75) == pytest.approx(0.0, abs=0.05 + 1e-9)
    _, (near_iy, near_ix) = ndimage.distance_transform_edt(~grid.occupied, return_indices=True)
    to_wall = np.arctan2(near_iy[iy, ix] - iy, near_ix[iy, ix] - ix)
    off = (to_wall - (poses[:, 2] + math.pi / 2) + math.pi) % (2 * math.pi) - math.pi
    share_left = float(np.mean(np.abs(off) <= math.radians(30.0)))
    assert share_left >= 0.95, share_left


def test_start_poses_depend_only_on_the_seed() -> None:
    sampler = StartSampler(load_map("office").grid)
    a = sampler.sample(np.random.default_rng(7), 50)
    b = sampler.sample(np.random.default_rng(7), 50)
    c = sampler.sample(np.random.default_rng(8), 50)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_map_without_free_space_raises(tmp_path: Path) -> None:
    world = _write_world(tmp_path, np.zeros((20, 20), dtype=np.uint8), (1.0, 1.0))
    with pytest.raises(WallfollowError, match="no free space") as info:
        load_map(world)
    assert str(world) in str(info.value)


def test_map_without_start_pose_raises(tmp_path: Path) -> None:
    """A 1 m x 1 m room: no free cell is 0.75 m from a wall."""
    pixels = np.full((50, 50), 255, dtype=np.uint8)
    pixels[0, :] = pixels[-1, :] = pixels[:, 0] = pixels[:, -1] = 0
    world = _write_world(tmp_path, pixels, (1.0, 1.0))
    grid = load_map(world).grid
    with pytest.raises(WallfollowError, match="no start pose") as info:
        StartSampler(grid, where=str(world)).sample(np.random.default_rng(0), 1)
    assert str(world) in str(info.value)
