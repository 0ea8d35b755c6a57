"""Typed values of a Stage world: numbers, strings, poses and sizes in metres and degrees, and the
warnings both interpreters (robots in :mod:`worldfile`, obstacles in :mod:`stage_models`) collect.

Every reader checks what it reads and raises a :class:`WallfollowError` naming the property's file and
line, so a bad value anywhere in a world file is one line that says what to change.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from wallfollow.errors import WallfollowError
from wallfollow.sim.worldsyntax import Entity, Property

Pose2 = tuple[float, float, float]  # x [m], y [m], yaw [deg], counter-clockwise
Pose3 = tuple[float, float, float, float]  # x [m], y [m], z [m], yaw [deg]

MAX_COORDINATE_M = 1e12  # keeps composed poses finite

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

_LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
_ANGLE_UNITS = {"degrees": 1.0, "radians": 180.0 / math.pi}


@dataclass(frozen=True)
class Units:
    """What one written length and angle unit are worth."""

    length_m: float = 1.0  # metres per written length unit
    angle_deg: float = 1.0  # degrees per written angle unit


def units_of(properties: Mapping[str, Property]) -> Units:
    """The world's ``unit_length`` and ``unit_angle`` (they apply to the whole file)."""
    length, angle = 1.0, 1.0
    if "unit_length" in properties:
        prop = properties["unit_length"]
        name = string(prop)
        if name not in _LENGTH_UNITS:
            raise WallfollowError(f'unit_length must be one of "m", "cm", "mm", got {name!r}', prop.where)
        length = _LENGTH_UNITS[name]
    if "unit_angle" in properties:
        prop = properties["unit_angle"]
        name = string(prop)
        if name not in _ANGLE_UNITS:
            raise WallfollowError(f'unit_angle must be "degrees" or "radians", got {name!r}', prop.where)
        angle = _ANGLE_UNITS[name]
    return Units(length, angle)


def numbers(prop: Property, counts: tuple[int, ...], what: str) -> tuple[float, ...]:
    """The property's values as numbers, checking how many there are."""
    if len(prop.values) not in counts or not all(isinstance(v, float) for v in prop.values):
        expected = " or ".join(str(c) for c in counts)
        raise WallfollowError(
            f"{prop.name} must be {expected} number(s) ({what}), got {show(prop)}", where=prop.where
        )
    return tuple(float(v) for v in prop.values)


def number(prop: Property) -> float:
    """A property holding one number."""
    return numbers(prop, (1,), "a single value")[0]


def integer(prop: Property) -> int:
    """A property holding one whole number."""
    value = number(prop)
    if value != int(value):
        raise WallfollowError(f"{prop.name} must be a whole number, got {show(prop)}", where=prop.where)
    return int(value)


def string(prop: Property) -> str:
    """A property holding one quoted string."""
    if len(prop.values) != 1 or not isinstance(prop.values[0], str):
        raise WallfollowError(f"{prop.name} must be a quoted string, got {show(prop)}", where=prop.where)
    return prop.values[0]


def show(prop: Property) -> str:
    """The property's value as written, for error messages."""
    parts = [f'"{v}"' if isinstance(v, str) else f"{v:g}" for v in prop.values]
    return f"[ {' '.join(parts)} ]" if prop.is_tuple else " ".join(parts) or "nothing"


def check_positive(value: float, prop: Property, what: str) -> float:
    """``value``, or an error at ``prop`` if it is not a positive number."""
    if not value > 0.0:
        raise WallfollowError(f"{what} must be positive, got {show(prop)}", where=prop.where)
    return value


def flag(entity: Entity, name: str, default: bool) -> bool:
    """A 0/1 property (any non-zero number is true)."""
    prop = entity.properties.get(name)
    return default if prop is None else number(prop) != 0.0


def name_of(entity: Entity) -> str:
    """The model's ``name``, or "" when it has none."""
    prop = entity.properties.get("name")
    return "" if prop is None else string(prop)


def yaw(deg: float) -> float:
    """Normalise to [-180, 180], exact for angles already in range."""
    return math.remainder(deg, 360.0) if abs(deg) > 180.0 else deg


def pose3(entity: Entity, units: Units, key: str = "pose") -> Pose3:
    """``pose`` (or ``origin``) as (x m, y m, z m, yaw deg): Stage 3/4 ``[x y z a]`` or Stage 2 ``[x y a]``
    (z 0); the origin when absent."""
    prop = entity.properties.get(key)
    if prop is None:
        return (0.0, 0.0, 0.0, 0.0)
    values = numbers(prop, (3, 4), "[x y a] or [x y z a]")
    x_m, y_m = values[0] * units.length_m, values[1] * units.length_m
    z_m = values[2] * units.length_m if len(values) == 4 else 0.0
    yaw_deg = values[-1] * units.angle_deg
    if not (max(abs(x_m), abs(y_m), abs(z_m)) <= MAX_COORDINATE_M and math.isfinite(yaw_deg)):
        raise WallfollowError(f"{key} is out of range, got {show(prop)}", where=prop.where)
    return (x_m, y_m, z_m, yaw(yaw_deg))


def pose(entity: Entity, units: Units) -> Pose2:
    """``pose`` in the plane: (x m, y m, yaw deg)."""
    x_m, y_m, _, yaw_deg = pose3(entity, units)
    return (x_m, y_m, yaw_deg)


def compose(parent: Pose2, child: Pose2) -> Pose2:
    """Planar pose composition: the child offset rotated by the parent's yaw, then added."""
    rad = math.radians(parent[2])
    c, s = math.cos(rad), math.sin(rad)
    x = parent[0] + c * child[0] - s * child[1]
    y = parent[1] + s * child[0] + c * child[1]
    return (x, y, yaw(parent[2] + child[2]))


def size3(entity: Entity, units: Units, default: tuple[float, float, float]) -> tuple[float, float, float]:
    """``size [x y z]`` in metres; ``[x y]`` keeps the default height and a fourth value is ignored, as
    Stage reads it."""
    prop = entity.properties.get("size")
    if prop is None:
        return default
    values = numbers(prop, (2, 3, 4), "[x y] or [x y z]")[:3]
    out = tuple(v * units.length_m for v in values)
    if not all(0.0 <= v <= MAX_COORDINATE_M for v in out):
        raise WallfollowError(
            f"size must be between 0 and the limit of {MAX_COORDINATE_M:g} m, got {show(prop)}",
            where=prop.where,
        )
    return (out[0], out[1], out[2] if len(out) == 3 else default[2])


class Warnings:
    """Collects warnings (what wallfollow cannot simulate), one per kind, in first-seen order; model
    types skipped whole carry their count. Notes (what it simulates its own way) are kept apart."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.order: dict[tuple[bool, str], None] = {}  # (is_type, type name or message)
        self.type_counts: dict[str, int] = {}
        self.type_notes: dict[str, str] = {}
        self.notes: dict[str, None] = {}

    def ignore_type(self, entity: Entity, why: str = "") -> None:
        """One more instance of a model type that cannot be simulated; ``why`` says what it is."""
        self.order.setdefault((True, entity.type_name), None)
        self.type_counts[entity.type_name] = self.type_counts.get(entity.type_name, 0) + 1
        if entity.root not in BUILTIN_TYPES:
            why = "not defined before use and not a Stage built-in"
        if why:
            self.type_notes.setdefault(entity.type_name, why)

    def add(self, message: str) -> None:
        """A warning, once however often it is added."""
        self.order.setdefault((False, message), None)

    def note(self, message: str) -> None:
        """A note, once however often it is added."""
        self.notes.setdefault(message, None)

    def result(self) -> tuple[str, ...]:
        """The warnings, each prefixed with the world file's name."""
        out: list[str] = []
        for is_type, text in self.order:
            if not is_type:
                out.append(f"{self.label}: {text}")
                continue
            count = self.type_counts[text]
            plural = "instance" if count == 1 else "instances"
            note = f"; {self.type_notes[text]}" if text in self.type_notes else ""
            out.append(f"{self.label}: ignored model type {text!r} ({count} {plural}{note})")
        return tuple(out)

    def note_result(self) -> tuple[str, ...]:
        """The notes, each prefixed with the world file's name."""
        return tuple(f"{self.label}: {text}" for text in self.notes)


def bitmap_path(prop: Property, what: str = "bitmap") -> Path:
    """The file a ``bitmap`` property names, relative to the world file that names it; WallfollowError
    (naming the file and line) when it is not there."""
    name = string(prop)
    base = Path(prop.path).parent
    try:
        path = Path(os.path.abspath(base / name))
        exists = path.is_file()
    except (OSError, ValueError):
        path, exists = base, False
    if not exists:
        raise WallfollowError(f"{what} {name!r} not found (looked for {path})", where=prop.where)
    return path
