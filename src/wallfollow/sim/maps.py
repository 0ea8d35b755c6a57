"""Resolve a built-in world name or a Stage world file into a map: parsed spec plus occupancy grid."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from wallfollow.errors import WallfollowError
from wallfollow.sim.grid import MAX_COARSE_RESOLUTION_M, OccupancyGrid
from wallfollow.sim.laser import LaserSpec
from wallfollow.sim.robot import RobotModel, pioneer2dx, pioneer3dx
from wallfollow.sim.worldfile import LaserModelSpec, RobotSpec, WorldSpec, load_worldfile

BUILTIN_WORLDS = ("small_room", "office", "hospital")
MAX_RESOLUTION_M = MAX_COARSE_RESOLUTION_M  # coarser cells cannot hold the 0.5 m GOOD band (nor doorways)


def builtin_world_path(name: str) -> Path:
    """Path of a built-in world file shipped in the package."""
    if name not in BUILTIN_WORLDS:
        raise WallfollowError(f"unknown built-in world {name!r}; choose one of {', '.join(BUILTIN_WORLDS)}")
    return Path(str(resources.files("wallfollow").joinpath("sim", "worlds", f"{name}.world")))


def resolve_world(name_or_path: str | Path) -> Path:
    """A built-in name, or a path to a Stage ``.world`` file that exists."""
    if isinstance(name_or_path, str) and name_or_path in BUILTIN_WORLDS:
        return builtin_world_path(name_or_path)
    path = Path(name_or_path)
    if not path.is_file():
        raise WallfollowError(
            f"no such world: {str(name_or_path)!r} is neither a built-in world "
            f"({', '.join(BUILTIN_WORLDS)}) nor a world file",
            str(name_or_path),
        )
    return path.resolve()


@dataclass(frozen=True, eq=False)
class LoadedMap:
    """A world file's parsed contents and the grid its floorplans make.

    Attributes:
        name: the built-in name or the file's stem.
        spec: what the parser found.
        grid: obstacles of all floorplans.
        collisions: False where a floorplan sets ``obstacle_return 0`` and the user opted in to Stage 4's
            behaviour of letting robots pass through it.
        warnings: what was skipped or reinterpreted.
    """

    name: str
    spec: WorldSpec
    grid: OccupancyGrid
    collisions: bool
    warnings: tuple[str, ...]


def check_resolution(resolution_m: float, where: str) -> float:
    """A cell size [m] given to override a world file's: finite, positive, at most ``MAX_RESOLUTION_M``."""
    if not (math.isfinite(resolution_m) and 0 < resolution_m <= MAX_RESOLUTION_M):
        raise WallfollowError(f"must be in (0, {MAX_RESOLUTION_M:g}] m, got {resolution_m:g}", where)
    return resolution_m


@functools.lru_cache(maxsize=16)
def _load(path: Path, stage4_obstacle_return: bool, name: str, resolution_m: float | None) -> LoadedMap:
    spec = load_worldfile(path)
    if not spec.floorplans:
        raise WallfollowError(
            "the world has no floorplan (a model with a bitmap) to build a map from", str(path)
        )
    res = spec.resolution_m if resolution_m is None else resolution_m
    grids = [
        OccupancyGrid.from_bitmap(fp.bitmap, fp.size_m, fp.pose, fp.boundary, res, fp.where)
        for fp in spec.floorplans
    ]
    grid = OccupancyGrid.union(grids, str(path))
    if grid.occupied.all():
        raise WallfollowError("the map has no free space", str(path))
    passable = any(not fp.obstacle_return for fp in spec.floorplans)
    collisions = not (stage4_obstacle_return and passable)
    return LoadedMap(name, spec, grid, collisions, spec.warnings + _misplaced_robots(spec, grid))


def _misplaced_robots(spec: WorldSpec, grid: OccupancyGrid) -> tuple[str, ...]:
    """A warning for each robot placed outside the map or inside an obstacle (Stage allows both)."""
    out = []
    for robot in spec.robots:
        x_m, y_m, _ = robot.pose
        ix, iy = grid.world_to_cell(x_m, y_m)
        inside = bool(grid.contains(ix, iy))
        if inside and not grid.occupied[int(iy), int(ix)]:
            continue
        where = "outside the map" if not inside else "inside an obstacle"
        label = robot.name or robot.type_name
        out.append(f"{spec.path.name}: robot {label!r} at ({x_m:g}, {y_m:g}) m is {where}")
    return tuple(out)


def load_map(
    name_or_path: str | Path, stage4_obstacle_return: bool = False, resolution_m: float | None = None
) -> LoadedMap:
    """Load (and cache) a map.

    Args:
        name_or_path: a built-in world name or a Stage world file.
        stage4_obstacle_return: honour ``obstacle_return 0`` on floorplans as Stage 4 does (robots drive
            through walls). By default floorplans are solid, as in the Stage the paper used.
        resolution_m: cell size [m] instead of the world file's ``resolution`` (a large floor loads at a
            coarser one); None keeps the file's.
    """
    if resolution_m is not None:
        check_resolution(resolution_m, "--resolution")
    path = resolve_world(name_or_path)
    name = str(name_or_path) if str(name_or_path) in BUILTIN_WORLDS else path.stem
    return _load(path, stage4_obstacle_return, name, resolution_m)


def robot_model_for(robot: RobotSpec) -> RobotModel:
    """The body of a robot found in a world file."""
    return pioneer3dx() if robot.model == "pioneer3dx" else pioneer2dx()


def laser_spec_for(laser: LaserModelSpec) -> LaserSpec:
    """Our laser for one found in a world file."""
    x, y, yaw = laser.pose
    return LaserSpec(
        fov_deg=laser.fov_deg,
        beams=laser.samples,
        max_range_m=laser.range_max_m,
        mount_x_m=x,
        mount_y_m=y,
        mount_yaw_deg=yaw,
    )
