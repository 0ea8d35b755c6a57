"""Stage worldfile reader: a Stage 2/3/4 world's robots and lasers, floorplans and every other model.

:mod:`wallfollow.sim.worldsyntax` parses the file as Stage does (includes, ``define`` chains, nested
models). This module interprets the instantiated models: Pioneer-based robots are the robots wallfollow
simulates (the first one's lasers and body heights; where they stand); every other model, the other robots
included, is a static obstacle with Stage's geometry (:mod:`wallfollow.sim.stage_models`). What cannot be
simulated is named once per kind in ``warnings``; what wallfollow simulates its own way is said in
``notes``. Every failure is a :class:`WallfollowError` naming the file and line.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from wallfollow.errors import WallfollowError
from wallfollow.sim.stage_models import (
    FLOORPLAN_TYPES,
    ModelBuilder,
    ModelSpec,
    Placement,
    child_placement,
    local_placement,
    model_size,
)
from wallfollow.sim.worldsyntax import Entity, instantiate, parse_worldfile, tokenize
from wallfollow.sim.worldvalues import (
    Pose2,
    Units,
    Warnings,
    bitmap_path,
    check_positive,
    flag,
    integer,
    name_of,
    number,
    numbers,
    pose,
    pose3,
    size3,
    string,
    units_of,
)

__all__ = [  # the syntax layer's entry points are re-exported: one module to import a world from
    "DEFAULT_RESOLUTION_M",
    "FloorplanSpec",
    "LaserModelSpec",
    "RobotSpec",
    "WorldSpec",
    "load_worldfile",
    "parse_worldfile",
    "tokenize",
]

DEFAULT_RESOLUTION_M = 0.02  # Stage's default raytrace grid cell
# A world without a robot is simulated with the built-in worlds' robot: a Pioneer 3DX 0.22 m tall whose
# laser sensor sits on its top (half the default 0.02 m transducer above it).
DEFAULT_BODY_Z_M = (0.0, 0.22)
DEFAULT_LASER_HEIGHT_M = 0.23

_ROBOT_TYPES = ("pioneer2dx", "pioneer3dx")
# The Pioneers' sizes (pioneer.inc), for worlds that name a Pioneer without including pioneer.inc.
_PIONEER_SIZE_M = {"pioneer2dx": (0.44, 0.38, 0.22), "pioneer3dx": (0.511, 0.4, 0.22)}
_STAGE3_LASER_SIZE_M = (0.15, 0.15, 0.2)  # Stage 3's laser model, for `sicklaser` without sick.inc
_MAX_LASER_SAMPLES = 100_000

# Stage defaults for a laser written the Stage 2/3 way (`laser( range_max 8 fov 180 samples 180 )`).
_STAGE3_LASER_RANGE_MIN_M = 0.0
_STAGE3_LASER_RANGE_MAX_M = 8.0
_STAGE3_LASER_FOV_DEG = 180.0
_STAGE3_LASER_SAMPLES = 180
# Stage 4 ranger sensor defaults (ModelRanger::Sensor).
_SENSOR_RANGE_MIN_M = 0.0
_SENSOR_RANGE_MAX_M = 5.0
_SENSOR_FOV_DEG = math.degrees(0.1)
_SENSOR_SAMPLES = 1
_SENSOR_SIZE_M = (0.02, 0.02, 0.02)
# The Pioneers' sonar ring: pioneer.inc mounts p3dx_sonar (and p2dx_sonar) with `pose [ 0 0 -0.03 0 ]` on the
# body, so the ranger stands on the body's top (0.22 m) dropped 0.03 m, at 0.19 m; each transducer's ray
# starts half the transducer's height above that (Stage's ranger sensor, as for a laser): 0.20 m for
# p3dxsonar (its `size [0.01 0.04]` keeps the sensor's default 0.02 m height), 0.195 m for p2dxsonar
# (0.01 m). A robot whose world gives it no sonar ranger gets p3dx_sonar mounted this way on its body.
PIONEER_SONAR_DROP_M = 0.03  # p3dx_sonar( pose [ 0 0 -0.03 0 ] ): below the body's top [m]
DEFAULT_SONAR_HEIGHT_M = DEFAULT_BODY_Z_M[1] - PIONEER_SONAR_DROP_M + _SENSOR_SIZE_M[2] / 2.0  # 0.20 m

# Stage's pioneer.inc velocity_bounds [xmin xmax ymin ymax zmin zmax amin amax]: wallfollow's own limits.
_PIONEER_VELOCITY_BOUNDS = (-0.5, 0.5, 0.0, 0.0, 0.0, 0.0, -90.0, 90.0)
# Robot properties wallfollow has no counterpart for (it starts robots at rest).
_ROBOT_UNSIMULATED_PROPS = ("velocity",)
# What wallfollow does its own way, and why that loses nothing.
_ROBOT_NOTES = {
    "acceleration_bounds": "acceleration_bounds: Stage applies them only under acceleration control; "
    "wallfollow sets velocities, as Player's position2d does",
    "odom_error": "odom_error: wallfollow reports exact poses (localization gps)",
}
_WORLD_NOTES = {
    "interval_sim": "interval_sim: wallfollow integrates motion exactly and senses every control cycle "
    "(episode.cycle_s) instead of stepping Stage's physics",
}


@dataclass(frozen=True)
class FloorplanSpec:
    """A floorplan/map model: a bitmap scaled to `size_m` and centred on `pose`, as Stage places it."""

    bitmap: Path  # absolute path, resolved relative to the world file that names it
    size_m: tuple[float, float]  # x, y extent of the bitmap's obstacle bounding box [m]
    pose: Pose2  # centre of the map in the world
    boundary: bool  # `boundary 1`: walls around the box
    obstacle_return: bool  # Stage 4's map.inc sets 0 (robots then pass through walls)
    where: str  # "path:line" of the model's opening, for error messages


@dataclass(frozen=True)
class LaserModelSpec:
    """A range finder found on a robot: sicklaser / laser / ranger with a sensor."""

    model: str  # the type name the user wrote (e.g. "sicklaser", "hokuyolaser")
    pose: Pose2  # mount pose relative to the robot's origin
    range_min_m: float
    range_max_m: float
    fov_deg: float
    samples: int
    height_m: float = DEFAULT_LASER_HEIGHT_M  # height of its rays above the floor (Stage's ray z test)


@dataclass(frozen=True)
class RobotSpec:
    """A Pioneer robot placed in the world, with the lasers mounted on it."""

    name: str  # the `name` property, or "" when absent
    model: str  # the recognised base: "pioneer2dx" or "pioneer3dx"
    type_name: str  # the type the user wrote (e.g. "trickedoutpioneer")
    pose: Pose2
    lasers: tuple[LaserModelSpec, ...]
    body_z_m: tuple[float, float] = DEFAULT_BODY_Z_M  # z range of its body's blocks [m]
    # Height of its sonar's rays [m]: its first ranger of one-sample sensors, else p3dx_sonar on its body.
    sonar_height_m: float = DEFAULT_SONAR_HEIGHT_M


@dataclass(frozen=True)
class WorldSpec:
    """Everything wallfollow takes from a world file, in metres and degrees."""

    path: Path
    resolution_m: float  # top-level `resolution`, Stage's default 0.02
    floorplans: tuple[FloorplanSpec, ...]
    robots: tuple[RobotSpec, ...]
    warnings: tuple[str, ...]  # what cannot be simulated, one per kind
    models: tuple[ModelSpec, ...] = ()  # every model that is not a simulated robot, nested ones included
    notes: tuple[str, ...] = ()  # what wallfollow simulates its own way
    laser_height_m: float = DEFAULT_LASER_HEIGHT_M  # the first robot's first laser
    body_z_m: tuple[float, float] = DEFAULT_BODY_Z_M  # the first robot's body
    sonar_height_m: float = DEFAULT_SONAR_HEIGHT_M  # the first robot's sonar


class _RobotReader:
    """A Pioneer robot: its lasers (with their heights), its sonar's height and its body's z range."""

    def __init__(self, units: Units, warnings: Warnings) -> None:
        self.units = units
        self.warnings = warnings

    def robot(self, entity: Entity) -> RobotSpec:
        self.physics(entity)
        model = next(t for t in entity.chain if t in _ROBOT_TYPES)
        size_m = size3(entity, self.units, _PIONEER_SIZE_M[model])
        frame = local_placement(entity, self.units)
        own = ModelBuilder(self.units, self.warnings).model(entity, frame, size_m)
        z_ranges = [b.z_m for b in own.blocks]
        body_z_m = (
            (min(z[0] for z in z_ranges), max(z[1] for z in z_ranges)) if z_ranges else DEFAULT_BODY_Z_M
        )
        robot_frame = Placement(0.0, 0.0, frame.z_m, 0.0)  # lasers are mounted relative to the robot
        height_m = size_m[2]
        stacks = flag(entity, "stack_children", True)
        lasers: list[LaserModelSpec] = []
        sonars: list[float] = []
        for child in entity.children:
            at = child_placement(robot_frame, height_m, stacks, local_placement(child, self.units))
            self.collect_lasers(child, at, lasers, sonars)
        mounted_m = frame.z_m + height_m - PIONEER_SONAR_DROP_M + _SENSOR_SIZE_M[2] / 2.0
        return RobotSpec(
            name=name_of(entity),
            model=model,
            type_name=entity.type_name,
            pose=pose(entity, self.units),
            lasers=tuple(lasers),
            body_z_m=body_z_m,
            sonar_height_m=sonars[0] if sonars else mounted_m,
        )

    def physics(self, entity: Entity) -> None:
        """Warn about the robot's physics wallfollow cannot reproduce; note what it does its own way."""
        props = entity.properties
        bounds = props.get("velocity_bounds")
        if bounds is not None and not _pioneer_bounds(bounds.values, self.units):
            self.warnings.add(
                "ignored robot property 'velocity_bounds' other than the Pioneer's: wallfollow clips "
                "commands to robot.max_speed_mps and robot.max_turn_rate_degps"
            )
        for prop_name in _ROBOT_UNSIMULATED_PROPS:
            if prop_name in props:
                self.warnings.add(f"ignored robot property {prop_name!r} (wallfollow starts robots at rest)")
        for prop_name, note in _ROBOT_NOTES.items():
            if prop_name in props:
                self.warnings.note(note)
        drive = props.get("drive")
        if drive is not None and string(drive) != "diff":
            self.warnings.add(
                f"ignored drive {string(drive)!r}: wallfollow simulates differential drive only"
            )
        localization = props.get("localization")
        if localization is not None and string(localization) == "odom":
            self.warnings.add("ignored localization 'odom': wallfollow reports exact (gps) poses")

    def collect_lasers(
        self, entity: Entity, at: Placement, out: list[LaserModelSpec], sonars: list[float]
    ) -> None:
        """Find lasers among a robot's parts, and the ray heights [m] of its one-sample ranger sensors
        (sonars, IR) in ``sonars``; body parts are skipped silently, other parts warned."""
        sensors = [c for c in entity.children if c.root == "sensor"]
        named_laser = any(t == "laser" or t.endswith("laser") for t in entity.chain)
        if entity.root == "ranger" or sensors:
            for sensor in sensors:
                laser = self.sensor_laser(entity, at, sensor)
                if laser is not None:
                    out.append(laser)
                else:
                    sonars.append(self.sensor_height(entity, at, sensor)[0])
            if sensors or not named_laser:
                return  # sonar arrays, and Stage 4 rangers without sensors, have no laser
        if named_laser:
            out.append(self.stage3_laser(entity, at))
            return
        if entity.root == "model":  # body parts and platforms: a laser may sit on one
            height_m = model_size(entity, self.units)[2]
            stacks = flag(entity, "stack_children", True)
            for child in entity.children:
                at_child = child_placement(at, height_m, stacks, local_placement(child, self.units))
                self.collect_lasers(child, at_child, out, sonars)
            return
        self.warnings.ignore_type(entity, "a part of the robot that wallfollow does not simulate")

    def sensor_laser(self, ranger: Entity, at: Placement, sensor: Entity) -> LaserModelSpec | None:
        """A Stage 4 ranger sensor with more than one sample is a laser; one sample is a sonar or IR."""
        props = sensor.properties
        samples = integer(props["samples"]) if "samples" in props else _SENSOR_SAMPLES
        if samples <= 1:
            return None
        range_min_m, range_max_m, fov_deg = _SENSOR_RANGE_MIN_M, _SENSOR_RANGE_MAX_M, _SENSOR_FOV_DEG
        if "view" in props:
            view = numbers(props["view"], (3,), "[range_min range_max fov]")
            range_min_m, range_max_m = view[0] * self.units.length_m, view[1] * self.units.length_m
            fov_deg = view[2] * self.units.angle_deg
        if "range" in props:
            lo_hi = numbers(props["range"], (2,), "[min max]")
            range_min_m, range_max_m = lo_hi[0] * self.units.length_m, lo_hi[1] * self.units.length_m
        range_min_m, range_max_m = self.stage3_ranges(sensor, range_min_m, range_max_m)
        if "fov" in props:
            fov_deg = number(props["fov"]) * self.units.angle_deg
        if "noise" in props:
            self.warnings.note("laser noise: set laser.noise_std_m in wallfollow's config instead")
        height_m, mount = self.sensor_height(ranger, at, sensor)
        return self.checked_laser(
            ranger.type_name, mount, (range_min_m, range_max_m), fov_deg, samples, sensor, height_m
        )

    def sensor_height(self, ranger: Entity, at: Placement, sensor: Entity) -> tuple[float, Pose2]:
        """A ranger sensor's ray height [m] and its mount (x [m], y [m], yaw [deg]) on the robot: Stage's
        ray origin is the ranger's pose and origin, then the sensor's pose, half the sensor's size up."""
        ox_m, oy_m, oz_m, oyaw_deg = pose3(ranger, self.units, "origin")
        sx_m, sy_m, sz_m, syaw_deg = pose3(sensor, self.units)
        body = child_placement(at, 0.0, False, Placement(ox_m, oy_m, oz_m, oyaw_deg))
        ray = child_placement(body, 0.0, False, Placement(sx_m, sy_m, sz_m, syaw_deg))
        height_m = ray.z_m + size3(sensor, self.units, _SENSOR_SIZE_M)[2] / 2.0
        return height_m, (ray.x_m, ray.y_m, ray.yaw_deg)

    def stage3_ranges(self, entity: Entity, range_min_m: float, range_max_m: float) -> tuple[float, float]:
        props = entity.properties
        if "range_min" in props:
            range_min_m = number(props["range_min"]) * self.units.length_m
        if "range_max" in props:
            range_max_m = number(props["range_max"]) * self.units.length_m
        return range_min_m, range_max_m

    def stage3_laser(self, entity: Entity, at: Placement) -> LaserModelSpec:
        """A laser written the Stage 2/3 way, with `range_min`, `range_max`, `fov`, `samples` on the model."""
        props = entity.properties
        range_min_m, range_max_m = _STAGE3_LASER_RANGE_MIN_M, _STAGE3_LASER_RANGE_MAX_M
        if "range" in props:
            lo_hi = numbers(props["range"], (2,), "[min max]")
            range_min_m, range_max_m = lo_hi[0] * self.units.length_m, lo_hi[1] * self.units.length_m
        range_min_m, range_max_m = self.stage3_ranges(entity, range_min_m, range_max_m)
        fov_deg = number(props["fov"]) * self.units.angle_deg if "fov" in props else _STAGE3_LASER_FOV_DEG
        samples = integer(props["samples"]) if "samples" in props else _STAGE3_LASER_SAMPLES
        size_z_m = size3(entity, self.units, _STAGE3_LASER_SIZE_M)[2]
        height_m = at.z_m + pose3(entity, self.units, "origin")[2] + size_z_m / 2.0
        mount = (at.x_m, at.y_m, at.yaw_deg)
        return self.checked_laser(
            entity.type_name, mount, (range_min_m, range_max_m), fov_deg, samples, entity, height_m
        )

    def checked_laser(
        self,
        model: str,
        mount: Pose2,
        range_m: tuple[float, float],
        fov_deg: float,
        samples: int,
        source: Entity,
        height_m: float,
    ) -> LaserModelSpec:
        """Reject lasers no simulator could run, pointing at the model that declares them."""
        range_min_m, range_max_m = range_m
        if not 0.0 <= range_min_m < range_max_m:
            raise WallfollowError(
                f"laser range must satisfy 0 <= min < max, got min {range_min_m:g} m, max {range_max_m:g} m",
                where=source.where,
            )
        if not 0.0 < fov_deg <= 360.0:
            raise WallfollowError(
                f"laser fov must be in (0, 360] degrees, got {fov_deg:g}", where=source.where
            )
        if not 1 <= samples <= _MAX_LASER_SAMPLES:
            raise WallfollowError(
                f"laser samples must be in [1, {_MAX_LASER_SAMPLES}], got {samples}", where=source.where
            )
        return LaserModelSpec(model, mount, range_min_m, range_max_m, fov_deg, samples, height_m)


def _pioneer_bounds(values: tuple[float | str, ...], units: Units) -> bool:
    """Whether velocity_bounds are the Pioneer's, which wallfollow's robot already has."""
    if len(values) != 8 or not all(isinstance(v, float) for v in values):
        return False
    scale = (units.length_m,) * 6 + (units.angle_deg,) * 2
    return all(
        math.isclose(float(v) * k, p, abs_tol=1e-9)
        for v, k, p in zip(values, scale, _PIONEER_VELOCITY_BOUNDS, strict=True)
    )


def _floorplan(entity: Entity, units: Units, warnings: Warnings) -> FloorplanSpec | None:
    """A floorplan/map with a bitmap (without one it is a plain model, a box of its size)."""
    bitmap_prop = entity.properties.get("bitmap")
    if bitmap_prop is None:
        return None
    label = name_of(entity) or entity.type_name
    bitmap_file = bitmap_path(bitmap_prop, "floorplan bitmap")
    size_prop = entity.properties.get("size")
    if size_prop is None:
        raise WallfollowError(
            f"floorplan {label!r} has a bitmap but no size: add size [x y z] in metres", where=entity.where
        )
    size = numbers(size_prop, (2, 3), "[x y] or [x y z]")
    size_m = (
        check_positive(size[0] * units.length_m, size_prop, "floorplan size"),
        check_positive(size[1] * units.length_m, size_prop, "floorplan size"),
    )
    obstacle_return = flag(entity, "obstacle_return", True)
    if not obstacle_return:
        warnings.note(
            f"floorplan {label!r} sets obstacle_return 0 (Stage 4's map.inc default): wallfollow keeps it "
            "solid, as the Stage of the paper did, unless stage4_obstacle_return is set"
        )
    return FloorplanSpec(
        bitmap=bitmap_file,
        size_m=size_m,
        pose=pose(entity, units),
        boundary=flag(entity, "boundary", False),
        obstacle_return=obstacle_return,
        where=entity.where,
    )


def load_worldfile(path: str | Path) -> WorldSpec:
    """Read a Stage world file into the robots wallfollow simulates and the models it rasterises.

    Args:
        path: the ``.world`` file; includes and bitmaps are found relative to the file that names them.

    Raises:
        WallfollowError: for anything wrong with the file, with ``where`` naming the file and line.
    """
    world_path = Path(path)
    try:
        parsed = parse_worldfile(world_path)
        entities = instantiate(parsed)
    except RecursionError:
        raise WallfollowError("world file nests too deeply", where=str(world_path)) from None
    units = units_of(parsed.properties)
    resolution_m = DEFAULT_RESOLUTION_M
    if "resolution" in parsed.properties:
        prop = parsed.properties["resolution"]
        resolution_m = check_positive(number(prop) * units.length_m, prop, "resolution")
    warnings = Warnings(world_path.name)
    for name, note in _WORLD_NOTES.items():
        if name in parsed.properties:
            warnings.note(note)
    robots, floorplans, models = _interpret(entities, units, warnings)
    laser_height_m = DEFAULT_LASER_HEIGHT_M
    if robots and robots[0].lasers:
        laser_height_m = robots[0].lasers[0].height_m
    return WorldSpec(
        path=Path(os.path.abspath(world_path)),
        resolution_m=resolution_m,
        floorplans=floorplans,
        robots=robots,
        warnings=warnings.result(),
        models=models,
        notes=warnings.note_result(),
        laser_height_m=laser_height_m,
        body_z_m=robots[0].body_z_m if robots else DEFAULT_BODY_Z_M,
        sonar_height_m=robots[0].sonar_height_m if robots else DEFAULT_SONAR_HEIGHT_M,
    )


def _interpret(
    entities: tuple[Entity, ...], units: Units, warnings: Warnings
) -> tuple[tuple[RobotSpec, ...], tuple[FloorplanSpec, ...], tuple[ModelSpec, ...]]:
    """The first Pioneer is the robot wallfollow simulates; the other Pioneers are read for their poses
    and lasers but, as every other model, go through Stage's model geometry: static obstacles, as Stage's
    robots are to each other."""
    builder = ModelBuilder(units, warnings)
    robots: list[RobotSpec] = []
    floorplans: list[FloorplanSpec] = []
    models: list[ModelSpec] = []
    for entity in entities:
        if entity.has_type(*_ROBOT_TYPES):
            simulated = not robots
            reader = _RobotReader(units, warnings if simulated else Warnings(""))
            robots.append(reader.robot(entity))
            if not simulated:
                size_m = size3(entity, units, _PIONEER_SIZE_M[robots[-1].model])
                builder.tree(entity, local_placement(entity, units), models, size_m)
            continue
        if entity.has_type(*FLOORPLAN_TYPES):
            floorplan = _floorplan(entity, units, warnings)
            if floorplan is not None:
                floorplans.append(floorplan)
        builder.tree(entity, local_placement(entity, units), models)
    return tuple(robots), tuple(floorplans), tuple(models)
