"""The numba kernels against plain-Python references and against each other."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests import naive
from tests.conftest import box_grid, random_grid
from wallfollow.sim import _kernels as sim_kernels
from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.laser import LaserSpec, RangeRegions, cast_rays
from wallfollow.sim.world import World

PAPER_REGIONS = RangeRegions((-45.0, -15.0, 15.0, 75.0, 135.0), 0.5, 1.0)


def test_wall_one_metre_ahead_reads_one_metre() -> None:
    occ = np.zeros((200, 300), dtype=np.bool_)
    occ[:, 150:] = True  # obstacle from x = 1.0 m (cell 150 at 0.02 m, origin -2 m)
    grid = OccupancyGrid(occ, 0.02, (-2.0, -2.0))
    world = World(grid, laser=LaserSpec(mount_yaw_deg=0.0))
    world.set_poses(np.array([[0.0, 0.0, 0.0]]))
    ranges = world.scan()
    assert ranges[0, 90] == pytest.approx(1.0, abs=grid.resolution_m)
    # 30 deg off the axis the same wall is 1 / cos(30 deg) away.
    assert ranges[0, 120] == pytest.approx(1.0 / math.cos(math.radians(30)), abs=grid.resolution_m)


def test_ray_caster_agrees_with_naive_oracle_on_10000_beams() -> None:
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(40):
        grid = random_grid(
            rng, int(rng.integers(10, 40)), int(rng.integers(10, 40)), float(rng.uniform(0.02, 0.2))
        )
        xmin, ymin, xmax, ymax = grid.bounds_m
        n = 250
        # Starts inside and around the grid; some inside obstacles (range 0).
        starts = np.stack([rng.uniform(xmin - 0.5, xmax + 0.5, n), rng.uniform(ymin - 0.5, ymax + 0.5, n)], 1)
        angles = rng.uniform(-math.pi, math.pi, n)
        angles[:10] = rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2], 10)  # axis-aligned beams too
        max_range = float(rng.uniform(0.5, 3.0))
        out = cast_rays(grid, starts, angles, max_range)
        for i in range(n):
            ref = naive.ray_range(grid, starts[i, 0], starts[i, 1], angles[i], max_range)
            assert abs(out[i] - ref) <= grid.resolution_m, (i, out[i], ref)
        checked += n
    assert checked >= 10_000


def test_fast_state_path_equals_discretised_full_scan_on_random_grids() -> None:
    rng = np.random.default_rng(8)
    for _ in range(20):
        grid = random_grid(rng, 60, 50, float(rng.uniform(0.01, 0.05)))
        for laser in (
            LaserSpec(),
            LaserSpec(max_range_m=0.8, mount_x_m=0.1),
            LaserSpec(fov_deg=270, beams=271),
        ):
            world = World(grid, n_robots=200, laser=laser)
            xmin, ymin, xmax, ymax = grid.bounds_m
            poses = np.stack(
                [rng.uniform(xmin, xmax, 200), rng.uniform(ymin, ymax, 200), rng.uniform(-4, 4, 200)], 1
            )
            world.set_poses(poses)
            regions = RangeRegions((-45.0, -15.0, 15.0, 75.0, 135.0), float(rng.uniform(0.1, 0.6)), 1.0)
            full = regions.classify_ranges(world.scan(), laser.bearings_deg)
            assert np.array_equal(world.classify(regions), full)


def test_rays_that_stay_inside_the_grid_skip_its_clipping_with_the_same_bits() -> None:
    """``_trace`` of a ray whose whole reach is inside the grid (``_boxed``) skips the clipping to the
    grid box and computes its divisions late; it must give the clipped trace's distance bit for bit."""
    rng = np.random.default_rng(11)
    grid = random_grid(rng, 240, 200, fill=0.02)
    free = grid.free_radius
    ny, nx = free.shape
    t_max = 30.0  # cells
    checked = 0
    while checked < 5000:
        gx, gy = float(rng.uniform(0, nx)), float(rng.uniform(0, ny))
        if not sim_kernels._boxed(free, gx, gy, t_max):
            continue
        t0 = sim_kernels._free_start(free, gx, gy)
        for angle in rng.uniform(-math.pi, math.pi, 10):
            c, s = math.cos(angle), math.sin(angle)
            boxed = sim_kernels._trace(free, grid.resolution_m, gx, gy, c, s, t_max, t0, True)
            clipped = sim_kernels._trace(free, grid.resolution_m, gx, gy, c, s, t_max, t0, False)
            assert boxed == clipped or (math.isinf(boxed) and math.isinf(clipped)), (gx, gy, angle)
            checked += 1
    # Near the edges the test says no, and rays are clipped.
    assert not sim_kernels._boxed(free, t_max, ny / 2, t_max)
    assert not sim_kernels._boxed(free, nx / 2, ny - t_max - 0.5, t_max)


def test_straight_line_spin_in_place_and_arc() -> None:
    world = World(box_grid(40.0, 40.0), n_robots=3)
    start = np.array([[0.0, 0.0, 0.3], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    world.set_poses(start)
    v, w = 0.4, math.radians(60)
    commands = np.array([[v, 0.0], [0.0, w], [v, w]])
    stalled = world.step(commands, cycles=40)  # 2 s
    assert not stalled.any()
    poses = world.poses
    assert poses[0] == pytest.approx(
        [2 * v * 0.8 * math.cos(0.3) / 0.8, 2 * v * math.sin(0.3), 0.3], abs=1e-9
    )
    assert poses[1, :2] == pytest.approx([0.0, 0.0], abs=1e-12)
    assert poses[1, 2] == pytest.approx(2 * w, abs=1e-9)
    # The arc's centre is (0, v/w); the robot stays on the circle of radius v/w around it.
    radius = v / w
    assert math.hypot(poses[2, 0], poses[2, 1] - radius) == pytest.approx(radius, abs=1e-9)
    assert poses[2] == pytest.approx(naive.unicycle(start[2], v, w, 2.0), abs=1e-9)


def test_commands_are_clipped_to_pioneer_limits() -> None:
    world = World(box_grid(40.0, 40.0))
    world.step(np.array([[5.0, 0.0]]), cycles=20)  # 1 s at the 0.5 m/s limit
    assert world.poses[0, 0] == pytest.approx(0.5, abs=1e-9)


def test_stall_leaves_pose_unchanged() -> None:
    world = World(box_grid(4.0, 4.0))
    # Footprint front is 0.21 m ahead of the centre; the wall's inner face is at x = 1.9 m.
    start = np.array([[1.9 - 0.22, 0.0, 0.0]])
    world.set_poses(start)
    stalled = world.step(np.array([[0.5, 0.0]]), cycles=5)
    assert stalled[0]
    assert np.array_equal(world.poses, start)
    # Backing away is possible.
    assert not world.step(np.array([[-0.5, 0.0]]), cycles=1)[0]


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_blocks=st.integers(5, 40))
def test_footprint_never_overlaps_an_obstacle_at_top_speed(seed: int, n_blocks: int) -> None:
    """100 examples x 20 robots x 50 steps = 10^5 random commands at the speed limits."""
    rng = np.random.default_rng(seed)
    occ = np.zeros((150, 150), dtype=np.bool_)
    occ[:, :3] = occ[:, -3:] = occ[:3, :] = occ[-3:, :] = True
    for _ in range(n_blocks):  # thin walls (one cell) and blocks
        x, y = rng.integers(0, 150, 2)
        w, h = rng.integers(1, 30, 2)
        occ[y : y + h, x : x + w] = True
    grid = OccupancyGrid(occ, 0.02, (0.0, 0.0))
    world = World(grid, n_robots=20)
    footprint = world.robot.footprint
    squares = naive.obstacle_squares(grid)
    poses: list[np.ndarray] = []
    for _ in range(10_000):  # free starting poses, checked with the oracle
        p = np.array([rng.uniform(0.3, 2.7), rng.uniform(0.3, 2.7), rng.uniform(-math.pi, math.pi)])
        if not naive.polygon_overlaps_grid(grid, naive.footprint_at(footprint, p), squares):
            poses.append(p)
        if len(poses) == 20:
            break
    assert len(poses) == 20
    world.set_poses(np.array(poses))
    for _ in range(50):
        commands = np.stack([rng.choice([-0.5, 0.5], 20), rng.choice([-1, 0, 1], 20) * math.radians(90)], 1)
        world.step(commands, cycles=1)
        for p in world.poses:
            assert not naive.polygon_overlaps_grid(grid, naive.footprint_at(footprint, p), squares)


def test_an_edge_the_distance_field_proves_clear_touches_no_obstacle_cell() -> None:
    """``_edge_clear`` lets the collision test skip a footprint edge's cell walk; wherever it says clear,
    the walk (``_segment_hits``) must find nothing, so skipping it never changes a collision."""
    rng = np.random.default_rng(12)
    occupied = rng.random((200, 200)) < 0.002  # sparse cells, so that many edges are provably clear
    grid = OccupancyGrid(occupied, 0.02, (0.0, 0.0))
    free, res = grid.free_radius, grid.resolution_m
    footprint = World(grid).robot.footprint
    k = footprint.shape[0]
    proved = 0
    hits = 0
    for _ in range(3000):
        gx, gy, th = rng.uniform(-5, 205), rng.uniform(-5, 205), rng.uniform(-4, 4)
        ct, st = math.cos(th), math.sin(th)
        pts = [(gx + (fx * ct - fy * st) / res, gy + (fx * st + fy * ct) / res) for fx, fy in footprint]
        for i in range(k):
            (px, py), (qx, qy) = pts[i - 1], pts[i]
            hit = sim_kernels._segment_hits(free, px, py, qx, qy)
            hits += hit
            if sim_kernels._edge_clear(free, px, py, footprint, i, k, res):
                proved += 1
                assert not hit, (gx, gy, th, i)
    assert proved > 5000 and hits > 100  # both cases occur often


def test_collision_check_agrees_with_oracle() -> None:
    rng = np.random.default_rng(9)
    grid = random_grid(rng, 60, 60, 0.01)
    world = World(grid)
    xmin, ymin, xmax, ymax = grid.bounds_m
    poses = np.stack(
        [rng.uniform(xmin, xmax, 2000), rng.uniform(ymin, ymax, 2000), rng.uniform(-4, 4, 2000)], 1
    )
    got = world.collides(poses)
    squares = naive.obstacle_squares(grid)
    for p, g in zip(poses, got, strict=True):
        assert g == naive.polygon_overlaps_grid(grid, naive.footprint_at(world.robot.footprint, p), squares)
