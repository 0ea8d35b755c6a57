"""Stage worldfile reader: the floorplans, Pioneer robots and their lasers a Stage 2/3/4 world describes.

:mod:`wallfollow.sim.worldsyntax` parses the file as Stage does (includes, ``define`` chains, nested
models); this module interprets the instantiated models, keeps only what wallfollow simulates and says, once
per kind, what it skipped. Every failure is a :class:`WallfollowError` naming the file and line.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from wallfollow.errors import WallfollowError
from wallfollow.sim.worldsyntax import Entity, Property, instantiate, parse_worldfile, tokenize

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

Pose2 = tuple[float, float, float]  # x [m], y [m], yaw [deg], counter-clockwise

DEFAULT_RESOLUTION_M = 0.02  # Stage's default raytrace grid cell

_MAX_LASER_SAMPLES = 100_000
_MAX_COORDINATE_M = 1e12  # keeps composed poses finite

# Stage's built-in model types (Stage 2-4); a `define` chain ends in one of these or in an unknown name.
BUILTIN_TYPES = frozenset(
    {
        "model",
        "position",
        "ranger",
        "sensor",
        "laser",
        "blobfinder",
        "fiducial",
        "gripper",
        "camera",
        "actuator",
        "bumper",
        "blinkenlight",
        "lightindicator",
        "block",
        "window",
        "floorplan",
        "map",
        "sonar",
        "ptz",
        "speech",
        "gps",
    }
)
_SILENT_TYPES = frozenset({"window", "block", "gui"})  # GUI and geometry: never models we would simulate
_FLOORPLAN_TYPES = ("floorplan", "map")
_ROBOT_TYPES = ("pioneer2dx", "pioneer3dx")

_LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
_ANGLE_UNITS = {"degrees": 1.0, "radians": 180.0 / math.pi}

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

# Robot properties that change physics wallfollow does not reproduce: warn once per name when present.
_ROBOT_PHYSICS_PROPS = ("velocity_bounds", "acceleration_bounds", "odom_error", "velocity")
# World properties that change the simulation and are not carried into WorldSpec.
_WORLD_PHYSICS_PROPS = ("interval_sim",)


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


@dataclass(frozen=True)
class RobotSpec:
    """A Pioneer robot placed in the world, with the lasers mounted on it."""

    name: str  # the `name` property, or "" when absent
    model: str  # the recognised base: "pioneer2dx" or "pioneer3dx"
    type_name: str  # the type the user wrote (e.g. "trickedoutpioneer")
    pose: Pose2
    lasers: tuple[LaserModelSpec, ...]


@dataclass(frozen=True)
class WorldSpec:
    """Everything wallfollow takes from a world file, in metres and degrees."""

    path: Path
    resolution_m: float  # top-level `resolution`, Stage's default 0.02
    floorplans: tuple[FloorplanSpec, ...]
    robots: tuple[RobotSpec, ...]
    warnings: tuple[str, ...]  # one per kind of thing skipped


@dataclass(frozen=True)
class _Units:
    length_m: float  # metres per written length unit
    angle_deg: float  # degrees per written angle unit


class _Warnings:
    """Collects warnings, one per kind, in first-seen order; ignored model types carry their count."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.order: dict[tuple[bool, str], None] = {}  # (is_type, type name or message)
        self.type_counts: dict[str, int] = {}
        self.unknown_types: set[str] = set()
        self.robot_types: set[str] = set()

    def ignore_type(self, entity: Entity) -> None:
        self.order.setdefault((True, entity.type_name), None)
        self.type_counts[entity.type_name] = self.type_counts.get(entity.type_name, 0) + 1
        if entity.root not in BUILTIN_TYPES:
            self.unknown_types.add(entity.type_name)
        elif entity.root == "position":
            self.robot_types.add(entity.type_name)

    def add(self, message: str) -> None:
        self.order.setdefault((False, message), None)

    def result(self) -> tuple[str, ...]:
        out: list[str] = []
        for is_type, text in self.order:
            if not is_type:
                out.append(f"{self.label}: {text}")
                continue
            count = self.type_counts[text]
            plural = "instance" if count == 1 else "instances"
            note = ""
            if text in self.unknown_types:
                note = "; not defined before use and not a Stage built-in"
            elif text in self.robot_types:
                note = "; only pioneer2dx/pioneer3dx-based robots are simulated"
            out.append(f"{self.label}: ignored model type {text!r} ({count} {plural}{note})")
        return tuple(out)


def _numbers(prop: Property, counts: tuple[int, ...], what: str) -> tuple[float, ...]:
    """The property's values as numbers, checking how many there are."""
    if len(prop.values) not in counts or not all(isinstance(v, float) for v in prop.values):
        expected = " or ".join(str(c) for c in counts)
        raise WallfollowError(
            f"{prop.name} must be {expected} number(s) ({what}), got {_show(prop)}", where=prop.where
        )
    return tuple(float(v) for v in prop.values)


def _number(prop: Property) -> float:
    return _numbers(prop, (1,), "a single value")[0]


def _int(prop: Property) -> int:
    value = _number(prop)
    if value != int(value):
        raise WallfollowError(f"{prop.name} must be a whole number, got {_show(prop)}", where=prop.where)
    return int(value)


def _string(prop: Property) -> str:
    if len(prop.values) != 1 or not isinstance(prop.values[0], str):
        raise WallfollowError(f"{prop.name} must be a quoted string, got {_show(prop)}", where=prop.where)
    return prop.values[0]


def _show(prop: Property) -> str:
    parts = [f'"{v}"' if isinstance(v, str) else f"{v:g}" for v in prop.values]
    return f"[ {' '.join(parts)} ]" if prop.is_tuple else " ".join(parts) or "nothing"


def _pose(entity: Entity, units: _Units) -> Pose2:
    """`pose` as (x m, y m, yaw deg): Stage 3/4 `[x y z a]` or Stage 2 `[x y a]`; default the origin."""
    prop = entity.properties.get("pose")
    if prop is None:
        return (0.0, 0.0, 0.0)
    values = _numbers(prop, (3, 4), "[x y a] or [x y z a]")
    x_m, y_m, yaw_deg = values[0] * units.length_m, values[1] * units.length_m, values[-1] * units.angle_deg
    if not (abs(x_m) <= _MAX_COORDINATE_M and abs(y_m) <= _MAX_COORDINATE_M and math.isfinite(yaw_deg)):
        raise WallfollowError(f"pose is out of range, got {_show(prop)}", where=prop.where)
    return (x_m, y_m, _yaw(yaw_deg))


def _yaw(deg: float) -> float:
    """Normalise to [-180, 180], exact for angles already in range."""
    return math.remainder(deg, 360.0) if abs(deg) > 180.0 else deg


def _compose(parent: Pose2, child: Pose2) -> Pose2:
    """Planar pose composition: the child offset rotated by the parent's yaw, then added."""
    yaw = math.radians(parent[2])
    c, s = math.cos(yaw), math.sin(yaw)
    x = parent[0] + c * child[0] - s * child[1]
    y = parent[1] + s * child[0] + c * child[1]
    return (x, y, _yaw(parent[2] + child[2]))


def _flag(entity: Entity, name: str, default: bool) -> bool:
    prop = entity.properties.get(name)
    return default if prop is None else _number(prop) != 0.0


def _name(entity: Entity) -> str:
    prop = entity.properties.get("name")
    return "" if prop is None else _string(prop)


def _check_positive(value: float, prop: Property, what: str) -> float:
    if not value > 0.0:
        raise WallfollowError(f"{what} must be positive, got {_show(prop)}", where=prop.where)
    return value


class _Interpreter:
    """Turns instantiated models into specs, warning once per kind of thing skipped."""

    def __init__(self, world_path: Path, units: _Units) -> None:
        self.units = units
        self.warnings = _Warnings(world_path.name)

    def floorplan(self, entity: Entity) -> FloorplanSpec | None:
        label = _name(entity) or entity.type_name
        bitmap_prop = entity.properties.get("bitmap")
        if bitmap_prop is None:
            self.warnings.add(f"floorplan {label!r} at {entity.where} has no bitmap; skipped")
            return None
        bitmap = _string(bitmap_prop)
        base = Path(bitmap_prop.path).parent
        try:
            bitmap_path = Path(os.path.abspath(base / bitmap))
            exists = bitmap_path.is_file()
        except (OSError, ValueError):
            exists = False
            bitmap_path = base
        if not exists:
            raise WallfollowError(
                f"floorplan bitmap {bitmap!r} not found (looked for {bitmap_path})", where=bitmap_prop.where
            )
        size_prop = entity.properties.get("size")
        if size_prop is None:
            raise WallfollowError(
                f"floorplan {label!r} has a bitmap but no size: add size [x y z] in metres",
                where=entity.where,
            )
        size = _numbers(size_prop, (2, 3), "[x y] or [x y z]")
        size_m = (
            _check_positive(size[0] * self.units.length_m, size_prop, "floorplan size"),
            _check_positive(size[1] * self.units.length_m, size_prop, "floorplan size"),
        )
        obstacle_return = _flag(entity, "obstacle_return", True)
        if not obstacle_return:
            self.warnings.add(
                f"floorplan {label!r} sets obstacle_return 0 (Stage 4's map.inc default); wallfollow treats "
                "it as solid unless you opt in to Stage 4's behaviour"
            )
        return FloorplanSpec(
            bitmap=bitmap_path,
            size_m=size_m,
            pose=_pose(entity, self.units),
            boundary=_flag(entity, "boundary", False),
            obstacle_return=obstacle_return,
            where=entity.where,
        )

    def robot(self, entity: Entity) -> RobotSpec:
        model = next(t for t in entity.chain if t in _ROBOT_TYPES)
        for prop_name in _ROBOT_PHYSICS_PROPS:
            if prop_name in entity.properties:
                self.warnings.add(
                    f"ignored robot property {prop_name!r} (wallfollow uses its own kinematics)"
                )
        drive = entity.properties.get("drive")
        if drive is not None and _string(drive) != "diff":
            self.warnings.add(
                f"ignored drive {_string(drive)!r}: wallfollow simulates differential drive only"
            )
        localization = entity.properties.get("localization")
        if localization is not None and _string(localization) == "odom":
            self.warnings.add("ignored localization 'odom': wallfollow reports exact (gps) poses")
        lasers: list[LaserModelSpec] = []
        for child in entity.children:
            self.collect_lasers(child, (0.0, 0.0, 0.0), lasers)
        return RobotSpec(
            name=_name(entity),
            model=model,
            type_name=entity.type_name,
            pose=_pose(entity, self.units),
            lasers=tuple(lasers),
        )

    def collect_lasers(self, entity: Entity, parent_pose: Pose2, out: list[LaserModelSpec]) -> None:
        """Find lasers among a robot's parts; sonars and body parts are skipped silently, others warned."""
        pose = _compose(parent_pose, _pose(entity, self.units))
        sensors = [c for c in entity.children if c.root == "sensor"]
        named_laser = any(t == "laser" or t.endswith("laser") for t in entity.chain)
        if entity.root == "ranger" or sensors:
            for sensor in sensors:
                laser = self.sensor_laser(entity.type_name, pose, sensor)
                if laser is not None:
                    out.append(laser)
            if sensors or not named_laser:
                return  # sonar arrays, and Stage 4 rangers without sensors, have no laser
        if named_laser:
            out.append(self.stage3_laser(entity, pose))
            return
        if entity.root == "model":  # body parts and platforms: a laser may sit on one
            for child in entity.children:
                self.collect_lasers(child, pose, out)
            return
        self.warnings.ignore_type(entity)

    def sensor_laser(self, model: str, ranger_pose: Pose2, sensor: Entity) -> LaserModelSpec | None:
        """A Stage 4 ranger sensor with more than one sample is a laser; one sample is a sonar or IR."""
        props = sensor.properties
        samples = _int(props["samples"]) if "samples" in props else _SENSOR_SAMPLES
        if samples <= 1:
            return None
        range_min_m, range_max_m, fov_deg = _SENSOR_RANGE_MIN_M, _SENSOR_RANGE_MAX_M, _SENSOR_FOV_DEG
        if "view" in props:
            view = _numbers(props["view"], (3,), "[range_min range_max fov]")
            range_min_m, range_max_m = view[0] * self.units.length_m, view[1] * self.units.length_m
            fov_deg = view[2] * self.units.angle_deg
        if "range" in props:
            lo_hi = _numbers(props["range"], (2,), "[min max]")
            range_min_m, range_max_m = lo_hi[0] * self.units.length_m, lo_hi[1] * self.units.length_m
        range_min_m, range_max_m = self.stage3_ranges(sensor, range_min_m, range_max_m)
        if "fov" in props:
            fov_deg = _number(props["fov"]) * self.units.angle_deg
        if "noise" in props:
            self.warnings.add("ignored laser property 'noise' (set noise in wallfollow's laser config)")
        pose = _compose(ranger_pose, _pose(sensor, self.units))
        return self.checked_laser(model, pose, range_min_m, range_max_m, fov_deg, samples, sensor)

    def stage3_ranges(self, entity: Entity, range_min_m: float, range_max_m: float) -> tuple[float, float]:
        props = entity.properties
        if "range_min" in props:
            range_min_m = _number(props["range_min"]) * self.units.length_m
        if "range_max" in props:
            range_max_m = _number(props["range_max"]) * self.units.length_m
        return range_min_m, range_max_m

    def stage3_laser(self, entity: Entity, pose: Pose2) -> LaserModelSpec:
        """A laser written the Stage 2/3 way, with `range_min`, `range_max`, `fov`, `samples` on the model."""
        props = entity.properties
        range_min_m, range_max_m = _STAGE3_LASER_RANGE_MIN_M, _STAGE3_LASER_RANGE_MAX_M
        if "range" in props:
            lo_hi = _numbers(props["range"], (2,), "[min max]")
            range_min_m, range_max_m = lo_hi[0] * self.units.length_m, lo_hi[1] * self.units.length_m
        range_min_m, range_max_m = self.stage3_ranges(entity, range_min_m, range_max_m)
        fov_deg = _number(props["fov"]) * self.units.angle_deg if "fov" in props else _STAGE3_LASER_FOV_DEG
        samples = _int(props["samples"]) if "samples" in props else _STAGE3_LASER_SAMPLES
        return self.checked_laser(entity.type_name, pose, range_min_m, range_max_m, fov_deg, samples, entity)

    def checked_laser(
        self,
        model: str,
        pose: Pose2,
        range_min_m: float,
        range_max_m: float,
        fov_deg: float,
        samples: int,
        source: Entity,
    ) -> LaserModelSpec:
        """Reject lasers no simulator could run, pointing at the model that declares them."""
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
        return LaserModelSpec(model, pose, range_min_m, range_max_m, fov_deg, samples)


def _units(properties: Mapping[str, Property]) -> _Units:
    length, angle = 1.0, 1.0
    if "unit_length" in properties:
        prop = properties["unit_length"]
        name = _string(prop)
        if name not in _LENGTH_UNITS:
            raise WallfollowError(f'unit_length must be one of "m", "cm", "mm", got {name!r}', prop.where)
        length = _LENGTH_UNITS[name]
    if "unit_angle" in properties:
        prop = properties["unit_angle"]
        name = _string(prop)
        if name not in _ANGLE_UNITS:
            raise WallfollowError(f'unit_angle must be "degrees" or "radians", got {name!r}', prop.where)
        angle = _ANGLE_UNITS[name]
    return _Units(length, angle)


def load_worldfile(path: str | Path) -> WorldSpec:
    """Read a Stage world file into the floorplans, robots and lasers wallfollow simulates.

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
    units = _units(parsed.properties)
    resolution_m = DEFAULT_RESOLUTION_M
    if "resolution" in parsed.properties:
        prop = parsed.properties["resolution"]
        resolution_m = _check_positive(_number(prop) * units.length_m, prop, "resolution")
    interpreter = _Interpreter(world_path, units)
    for name in _WORLD_PHYSICS_PROPS:
        if name in parsed.properties:
            interpreter.warnings.add(f"ignored world property {name!r} (not simulated by wallfollow)")
    floorplans: list[FloorplanSpec] = []
    robots: list[RobotSpec] = []
    for entity in entities:
        if entity.has_type(*_SILENT_TYPES):
            continue
        if entity.has_type(*_FLOORPLAN_TYPES):
            floorplan = interpreter.floorplan(entity)
            if floorplan is not None:
                floorplans.append(floorplan)
        elif entity.has_type(*_ROBOT_TYPES):
            robots.append(interpreter.robot(entity))
        else:
            interpreter.warnings.ignore_type(entity)
    return WorldSpec(
        path=Path(os.path.abspath(world_path)),
        resolution_m=resolution_m,
        floorplans=tuple(floorplans),
        robots=tuple(robots),
        warnings=interpreter.warnings.result(),
    )
