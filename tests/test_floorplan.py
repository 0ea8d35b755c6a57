"""The procedural floor-plan generator: seeded, Stage-readable, doors of 0.8-1.6 m, enclosed and reachable."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from wallfollow.errors import WallfollowError
from wallfollow.sim.floorplan import Door, Floorplan, generate
from wallfollow.sim.floorplan_io import write_floorplan
from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.maps import load_map
from wallfollow.sim.rooms import PIXEL_M, Box, Room, px
from wallfollow.sim.starts import StartSampler

SEEDS = range(24)  # enough to meet every template, feature and symmetry


@pytest.fixture(scope="module")
def plans() -> dict[int, Floorplan]:
    return {seed: generate(np.random.default_rng(seed)) for seed in SEEDS}


@pytest.fixture(scope="module")
def grids(plans: dict[int, Floorplan]) -> dict[int, OccupancyGrid]:
    """Each plan's grid, built once (its clearance field is cached on it)."""
    return {seed: plan.grid() for seed, plan in plans.items()}


def _cell(grid: OccupancyGrid, x_m: float, y_m: float) -> tuple[int, int]:
    ix, iy = grid.world_to_cell(x_m, y_m)
    return int(ix), int(iy)


def _free_run(grid: OccupancyGrid, ix: int, iy: int, dx: int, dy: int) -> int:
    """Free cells from (ix, iy) in direction (dx, dy) before the first obstacle, (ix, iy) excluded."""
    n = 0
    while not grid.occupied[iy + (n + 1) * dy, ix + (n + 1) * dx]:
        n += 1
    return n


def test_same_seed_same_plan_and_same_bytes(tmp_path: Path) -> None:
    a, b = generate(np.random.default_rng(7)), generate(np.random.default_rng(7))
    assert np.array_equal(a.solid, b.solid)
    assert (a.doors, a.pillars, dict(a.counts), a.robot_pose) == (
        b.doors,
        b.pillars,
        dict(b.counts),
        b.robot_pose,
    )
    write_floorplan(a, tmp_path / "a", "plan")
    write_floorplan(b, tmp_path / "b", "plan")
    for name in ("plan.png", "plan.world", "plan.doors.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    c = generate(np.random.default_rng(8))
    assert a.solid.shape != c.solid.shape or not np.array_equal(a.solid, c.solid)


def test_doors_are_0_8_to_1_6_m_wide_between_jambs(
    plans: dict[int, Floorplan], grids: dict[int, OccupancyGrid]
) -> None:
    """From a door's centre the free run along its wall ends at both jambs, exactly its width apart; the
    opening is clear through the wall and 0.4 m beyond it on both sides."""
    checked = 0
    for seed, plan in plans.items():
        grid = grids[seed]
        for door in plan.doors:
            assert 0.8 - 1e-9 <= door.width_m <= 1.6 + 1e-9
            ix, iy = _cell(grid, door.x_m, door.y_m)
            along, across = ((1, 0), (0, 1)) if door.along_x else ((0, 1), (1, 0))
            free = 1 + _free_run(grid, ix, iy, *along) + _free_run(grid, ix, iy, -along[0], -along[1])
            assert free * PIXEL_M == pytest.approx(door.width_m, abs=PIXEL_M + 1e-9)
            beyond = px(0.4)
            assert _free_run(grid, ix, iy, *across) >= beyond
            assert _free_run(grid, ix, iy, -across[0], -across[1]) >= beyond
            checked += 1
    assert checked > 5 * len(plans)


def test_every_plan_is_enclosed_by_its_outer_walls(plans: dict[int, Floorplan]) -> None:
    """The outer walls touch the bitmap's edges: no free cell is connected to the outside."""
    for plan in plans.values():
        s = plan.solid
        assert s[0, :].all() and s[-1, :].all() and s[:, 0].all() and s[:, -1].all()
        assert (~s).sum() > 0.5 * s.size  # a building, not a block


def test_free_space_is_one_piece_the_robot_reaches(grids: dict[int, OccupancyGrid]) -> None:
    """Every cell with 0.5 m of room around it lies in one component of the cells 0.3 m from obstacles
    (a Pioneer is 0.4 m wide): doors are passable and no room is cut off by furniture or pillars."""
    for seed, grid in grids.items():
        clearance = grid.clearance_m
        labels, n = ndimage.label(clearance >= 0.3, structure=np.ones((3, 3)))
        roomy = labels[clearance >= 0.5]
        assert n >= 1
        assert np.unique(roomy).size == 1, f"seed {seed}: {np.unique(roomy).size} separate parts"


def test_every_plan_loads_as_a_stage_world_with_start_poses(
    plans: dict[int, Floorplan], tmp_path: Path
) -> None:
    for seed, plan in list(plans.items())[:8]:
        world = write_floorplan(plan, tmp_path, f"gen-{seed}")
        loaded = load_map(world)
        assert loaded.grid.shape == plan.solid.shape
        assert np.array_equal(loaded.grid.occupied, plan.solid)
        assert loaded.grid.origin_m == pytest.approx(plan.origin_m)
        assert loaded.spec.robots[0].model == "pioneer3dx"
        assert loaded.spec.robots[0].pose == pytest.approx(plan.robot_pose)
        starts = StartSampler(loaded.grid, 0.75, 0.05, where=world.name)
        assert starts.count > 200
        x, y, _ = plan.robot_pose
        ix, iy = _cell(loaded.grid, x, y)
        assert abs(loaded.grid.clearance_m[iy, ix] - 0.75) <= 0.05 + PIXEL_M


def test_plans_hold_every_kind_of_feature(plans: dict[int, Floorplan]) -> None:
    seen: set[str] = set()
    for plan in plans.values():
        seen |= {k for k, v in plan.counts.items() if v > 0}
    assert seen >= {"rooms", "doors", "alcoves", "wall_ends", "round_pillars", "square_pillars", "furniture",
                    "lobbies", "columns", "left_out"}  # fmt: skip
    sizes = {plan.solid.shape for plan in plans.values()}
    assert len(sizes) == len(plans)
    tall = sum(plan.size_m[1] > plan.size_m[0] for plan in plans.values())
    assert 0 < tall < len(plans)  # turned both ways


def test_pillars_stand_where_the_plan_says(
    plans: dict[int, Floorplan], grids: dict[int, OccupancyGrid]
) -> None:
    n_round = 0
    for seed, plan in plans.items():
        grid = grids[seed]
        for p in plan.pillars:
            ix, iy = _cell(grid, p.x_m, p.y_m)
            assert grid.occupied[iy, ix]
            corner = _cell(grid, p.x_m + 0.48 * p.size_m, p.y_m + 0.48 * p.size_m)
            assert grid.occupied[corner[1], corner[0]] != p.round  # a disc leaves its square's corners free
            assert grid.clearance_m[iy, ix] == 0.0
            n_round += p.round
    assert n_round > 0


def test_room_fits_keeps_gaps_closed_or_wide() -> None:
    room = Room(Box(0, 0, 200, 150))  # 4 x 3 m
    assert room.fits(Box(0, 0, 40, 40))  # in a corner
    assert room.fits(Box(50, 0, 90, 40))  # 1.0 m from the west wall, against the south wall
    assert not room.fits(Box(25, 0, 65, 40))  # 0.5 m from the west wall: a slot the robot cannot pass
    room.items.append(Box(50, 0, 90, 40))
    assert not room.fits(Box(120, 0, 160, 40))  # 0.6 m from the first block
    assert room.fits(Box(140, 0, 200, 40))
    room.zones.append(Box(90, 100, 150, 150))
    assert not room.fits(Box(100, 110, 200, 150))  # in front of a door
    assert not room.fits(Box(-1, 0, 40, 40))  # outside the room


def test_door_records_are_plain_numbers(plans: dict[int, Floorplan]) -> None:
    door = plans[0].doors[0]
    assert isinstance(door, Door)
    assert all(math.isfinite(v) for v in (door.x_m, door.y_m, door.width_m))


def test_a_bad_name_is_refused(tmp_path: Path) -> None:
    plan = generate(np.random.default_rng(0))
    for name in ("", "a/b", ".hidden", 'q"uote'):
        with pytest.raises(WallfollowError, match="plain file name"):
            write_floorplan(plan, tmp_path, name)
