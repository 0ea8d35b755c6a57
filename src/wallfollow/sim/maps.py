"""Resolve a world (a built-in name, a Stage world file or a ROS map_server YAML) into a map: what the
laser sees, what the sonar sees, what the robot's body hits, and what the file said."""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.errors import WallfollowError
from wallfollow.sim.floorplan import generate
from wallfollow.sim.grid import MAX_COARSE_RESOLUTION_M, OccupancyGrid
from wallfollow.sim.laser import LaserSpec
from wallfollow.sim.layers import stage_layers
from wallfollow.sim.mapserver import is_map_server_yaml, load_map_server
from wallfollow.sim.robot import RobotModel, pioneer2dx, pioneer3dx
from wallfollow.sim.rooms import PIXEL_M
from wallfollow.sim.starts import StartSampler
from wallfollow.sim.worldfile import LaserModelSpec, RobotSpec, WorldSpec, load_worldfile

BUILTIN_WORLDS = ("small_room", "office", "hospital")
MAX_RESOLUTION_M = MAX_COARSE_RESOLUTION_M  # coarser cells cannot hold the 0.5 m GOOD band (nor doorways)

BoolArray = NDArray[np.bool_]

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
    """Whether a world name is a path to a file (not a built-in world or a ``generated:`` one)."""
    return name not in BUILTIN_WORLDS and not name.startswith(GENERATED_PREFIX)


def builtin_world_path(name: str) -> Path:
    """Path of a built-in world file shipped in the package."""
    if name not in BUILTIN_WORLDS:
        raise WallfollowError(f"unknown built-in world {name!r}; choose one of {', '.join(BUILTIN_WORLDS)}")
    return Path(str(resources.files("wallfollow").joinpath("sim", "worlds", f"{name}.world")))


def resolve_world(name_or_path: str | Path) -> Path:
    """A built-in name, a path to a Stage ``.world`` file or a map_server ``.yaml`` that exists (a
    ``generated:SEED`` name is checked and returned as it is: it names no file)."""
    if generated_seed(name_or_path) is not None:
        return Path(name_or_path)
    if isinstance(name_or_path, str) and name_or_path in BUILTIN_WORLDS:
        return builtin_world_path(name_or_path)
    path = Path(name_or_path)
    if not path.is_file():
        raise WallfollowError(
            f"no such world: {str(name_or_path)!r} is neither a built-in world "
            f"({', '.join(BUILTIN_WORLDS)}) nor a world file (.world, or a map_server .yaml)",
            str(name_or_path),
        )
    return path.resolve()


@dataclass(frozen=True, eq=False)
class LoadedMap:
    """A world's contents and the layers they make.

    Attributes:
        name: the built-in name or the file's stem.
        spec: what the file said (robots, lasers, models; a map_server map has none of them).
        grid: what the laser sees.
        collisions: False when nothing stops the robot (Stage 4's ``obstacle_return 0`` floorplans, opted in).
        warnings: what cannot be simulated.
        body_grid: what the robot's body hits, on the frame of ``grid`` (``grid`` itself when they agree).
        notes: what wallfollow simulates its own way.
        models: per model kind, how many went into the laser, sonar and body layers and why others did not.
        outside: cells of Stage ``boundary`` walls: the box of a map, not the walls of a building.
        sonar_grid: what the sonar sees, on the frame of ``grid`` (``grid`` itself when they agree, and
            always where the world has no models: a map_server map, a generated or a bitmap-only world).
        known_starts: a sampler on ``grid`` made before the map (the generator's): a start sampler with
            its parameters takes its results (``StartSampler.like``).
    """

    name: str
    spec: WorldSpec
    grid: OccupancyGrid
    collisions: bool
    warnings: tuple[str, ...]
    body_grid: OccupancyGrid | None = None
    notes: tuple[str, ...] = ()
    models: dict[str, dict[str, Any]] = field(default_factory=dict)
    outside: BoolArray | None = None
    sonar_grid: OccupancyGrid | None = None
    known_starts: StartSampler | None = field(default=None, repr=False)
    _samplers: dict[tuple[float, float, str], StartSampler] = field(default_factory=dict, repr=False)

    @property
    def body(self) -> OccupancyGrid:
        """What the robot's body hits."""
        return self.grid if self.body_grid is None else self.body_grid

    @property
    def sonar(self) -> OccupancyGrid:
        """What the sonar sees."""
        return self.grid if self.sonar_grid is None else self.sonar_grid

    def start_sampler(
        self, distance_m: float = 0.75, tolerance_m: float = 0.05, where: str | None = None
    ) -> StartSampler:
        """Start poses next to a wall the laser sees, in enclosed free space the body fits (one sampler per
        distance, tolerance and name: its candidates depend on nothing else, and take a second to find)."""
        key = (float(distance_m), float(tolerance_m), where or str(self.spec.path))
        if key not in self._samplers:
            self._samplers[key] = StartSampler(
                self.grid,
                key[0],
                key[1],
                where=key[2],
                body_grid=self.body_grid,
                outside=self.outside,
                homes_m=tuple((r.pose[0], r.pose[1]) for r in self.spec.robots),
                like=self.known_starts,
            )
        return self._samplers[key]


def _load_stage(path: Path, stage4_obstacle_return: bool, name: str, resolution_m: float | None) -> LoadedMap:
    spec = load_worldfile(path)
    if resolution_m is not None:
        spec = dataclasses.replace(spec, resolution_m=resolution_m)
    layers = stage_layers(spec, solid_floorplans=not stage4_obstacle_return)
    if (layers.laser.occupied | layers.body.occupied).all():
        raise WallfollowError("the map has no free space", str(path))
    body = None if layers.body is layers.laser else layers.body
    sonar = None if layers.sonar is layers.laser else layers.sonar
    collisions = bool(layers.body.occupied.any())
    warnings = spec.warnings + _misplaced_robots(spec, layers.laser, layers.body)
    return LoadedMap(
        name,
        spec,
        layers.laser,
        collisions,
        warnings,
        body,
        spec.notes,
        layers.report,
        layers.outside,
        sonar_grid=sonar,
    )


def _load_map_server(path: Path, name: str, resolution_m: float | None) -> LoadedMap:
    mapped = load_map_server(path)
    if resolution_m is not None and not math.isclose(resolution_m, mapped.grid.resolution_m):
        raise WallfollowError(
            f"a map_server map keeps its image's resolution ({mapped.grid.resolution_m:g} m); "
            "--resolution and resolution_m apply to Stage worlds",
            str(path),
        )
    if mapped.grid.occupied.all():
        raise WallfollowError("the map has no free space", str(path))
    spec = WorldSpec(
        path=path,
        resolution_m=mapped.grid.resolution_m,
        floorplans=(),
        robots=(),
        warnings=(),
        notes=mapped.notes,
    )
    return LoadedMap(name, spec, mapped.grid, bool(mapped.grid.occupied.any()), (), None, mapped.notes)


def check_resolution(resolution_m: float, where: str) -> float:
    """A cell size [m] given to override a world file's: finite, positive, at most ``MAX_RESOLUTION_M``."""
    if not (math.isfinite(resolution_m) and 0 < resolution_m <= MAX_RESOLUTION_M):
        raise WallfollowError(f"must be in (0, {MAX_RESOLUTION_M:g}] m, got {resolution_m:g}", where)
    return resolution_m


@functools.lru_cache(maxsize=16)
def _load(path: Path, stage4_obstacle_return: bool, name: str, resolution_m: float | None) -> LoadedMap:
    if is_map_server_yaml(path):
        return _load_map_server(path, name, resolution_m)
    return _load_stage(path, stage4_obstacle_return, name, resolution_m)


def _misplaced_robots(spec: WorldSpec, laser: OccupancyGrid, body: OccupancyGrid) -> tuple[str, ...]:
    """A warning when the simulated robot (the world's first; the others stand as obstacles) is placed
    outside the map or inside an obstacle (Stage allows both)."""
    out = []
    for robot in spec.robots[:1]:
        x_m, y_m, _ = robot.pose
        ix, iy = laser.world_to_cell(x_m, y_m)
        inside = bool(laser.contains(ix, iy))
        if inside and not (laser.occupied[int(iy), int(ix)] or body.occupied[int(iy), int(ix)]):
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
        name_or_path: a built-in world name, a Stage world file or a map_server YAML.
        stage4_obstacle_return: honour ``obstacle_return 0`` on floorplans as Stage 4 does (robots drive
            through walls). By default floorplans are solid, as in the Stage the paper used; other models
            with ``obstacle_return 0`` let robots through either way, as in every Stage.
        resolution_m: cell size [m] instead of the world file's ``resolution`` (a large floor loads at a
            coarser one); None keeps the file's.
    """
    if resolution_m is not None:
        check_resolution(resolution_m, "--resolution")
    seed = generated_seed(name_or_path)
    if seed is not None:
        if resolution_m is not None and not math.isclose(resolution_m, PIXEL_M):
            raise WallfollowError(
                f"a generated world has {PIXEL_M:g} m cells; --resolution applies to Stage worlds",
                str(name_or_path),
            )
        return _load_generated(seed)
    path = resolve_world(name_or_path)
    name = str(name_or_path) if str(name_or_path) in BUILTIN_WORLDS else path.stem
    return _load(path, stage4_obstacle_return, name, resolution_m)


@functools.lru_cache(maxsize=16)
def _load_generated(seed: int) -> LoadedMap:
    """The generator's plan for ``seed`` as a map, as its world file would load (solid walls, no models)."""
    plan = generate(np.random.default_rng(seed))
    name = f"{GENERATED_PREFIX}{seed}"
    x, y, yaw = plan.robot_pose
    robot = RobotSpec("robot", "pioneer3dx", "pioneer3dx", (x, y, yaw), ())
    spec = WorldSpec(Path(name), PIXEL_M, (), (robot,), ())
    return LoadedMap(name, spec, plan.grid(), True, (), known_starts=plan.starts)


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
