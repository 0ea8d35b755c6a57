"""Resolve a built-in world name or a Stage world file into a map: parsed spec plus occupancy grid."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from wallfollow.errors import WallfollowError
from wallfollow.sim.floorplan import generate
from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.laser import LaserSpec
from wallfollow.sim.robot import RobotModel, pioneer2dx, pioneer3dx
from wallfollow.sim.rooms import PIXEL_M
from wallfollow.sim.worldfile import LaserModelSpec, RobotSpec, WorldSpec, load_worldfile

BUILTIN_WORLDS = ("small_room", "office", "hospital")
GENERATED_PREFIX = "generated:"  # "generated:SEED" names the generator's floor plan for SEED, built in memory


def generated_seed(name: str | Path) -> int | None:
    """The seed of a ``generated:SEED`` world name, None for any other name; a malformed seed is an error."""
    if not isinstance(name, str) or not name.startswith(GENERATED_PREFIX):
        return None
    text = name[len(GENERATED_PREFIX) :]
    if not text.isdigit() or len(text) > 18:
        raise WallfollowError(f"{name!r}: a generated world is generated:SEED with SEED a whole number >= 0")
    return int(text)


def is_world_file(name: str) -> bool:
    """Whether a world name is a path to a file (not a built-in or a generated world)."""
    return name not in BUILTIN_WORLDS and generated_seed(name) is None


def builtin_world_path(name: str) -> Path:
    """Path of a built-in world file shipped in the package."""
    if name not in BUILTIN_WORLDS:
        raise WallfollowError(f"unknown built-in world {name!r}; choose one of {', '.join(BUILTIN_WORLDS)}")
    return Path(str(resources.files("wallfollow").joinpath("sim", "worlds", f"{name}.world")))


def resolve_world(name_or_path: str | Path) -> Path:
    """A built-in name, or a path to a Stage ``.world`` file that exists (a ``generated:SEED`` name is
    checked and returned as it is: it names no file)."""
    if generated_seed(name_or_path) is not None:
        return Path(name_or_path)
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


@functools.lru_cache(maxsize=16)
def _load(path: Path, stage4_obstacle_return: bool, name: str) -> LoadedMap:
    spec = load_worldfile(path)
    if not spec.floorplans:
        raise WallfollowError(
            "the world has no floorplan (a model with a bitmap) to build a map from", str(path)
        )
    grids = [
        OccupancyGrid.from_bitmap(fp.bitmap, fp.size_m, fp.pose, fp.boundary, spec.resolution_m, fp.where)
        for fp in spec.floorplans
    ]
    grid = OccupancyGrid.union(grids)
    if grid.occupied.all():
        raise WallfollowError("the map has no free space", str(path))
    passable = any(not fp.obstacle_return for fp in spec.floorplans)
    collisions = not (stage4_obstacle_return and passable)
    return LoadedMap(name, spec, grid, collisions, spec.warnings)


def load_map(name_or_path: str | Path, stage4_obstacle_return: bool = False) -> LoadedMap:
    """Load (and cache) a map.

    Args:
        name_or_path: a built-in world name or a Stage world file.
        stage4_obstacle_return: honour ``obstacle_return 0`` on floorplans as Stage 4 does (robots drive
            through walls). By default floorplans are solid, as in the Stage the paper used.
    """
    seed = generated_seed(name_or_path)
    if seed is not None:
        return _load_generated(seed)
    path = resolve_world(name_or_path)
    name = str(name_or_path) if str(name_or_path) in BUILTIN_WORLDS else path.stem
    return _load(path, stage4_obstacle_return, name)


@functools.lru_cache(maxsize=16)
def _load_generated(seed: int) -> LoadedMap:
    """The generator's plan for ``seed`` as a map, as its world file would load (solid walls, no models)."""
    plan = generate(np.random.default_rng(seed))
    name = f"{GENERATED_PREFIX}{seed}"
    x, y, yaw = plan.robot_pose
    robot = RobotSpec("robot", "pioneer3dx", "pioneer3dx", (x, y, yaw), ())
    spec = WorldSpec(Path(name), PIXEL_M, (), (robot,), ())
    return LoadedMap(name, spec, plan.grid(), True, ())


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
