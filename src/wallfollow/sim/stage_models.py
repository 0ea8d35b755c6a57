"""Stage models as obstacles: where each model's body lands in the world, and what it stops.

A Stage model is a group of *blocks* (extruded polygons) or a *bitmap*, scaled as a whole to the model's
``size``: the bounding box of all its block points is stretched to ``size`` x and y and centred on the
model's ``pose`` shifted by its ``origin``; block z ranges are scaled so the tallest reaches ``size`` z. A
model without blocks or bitmap is one unit square, so it is a box of its size. Children are placed relative
to their parent, and stacked on its top (``stack_children 1``, Stage's default). ``obstacle_return`` (default
1) makes the body stop robots; a negative ``ranger_return`` (Stage 4) or ``laser_return 0`` (Stage 3) makes it
invisible to lasers (and sonars: both are Stage rangers). Which block goes into which of the simulator's
layers is decided later, against the laser's, the sonar's and the body's heights (:func:`in_ranger_layer`,
:func:`in_body_layer`), as Stage's 3-D blocks are.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from wallfollow.errors import WallfollowError
from wallfollow.sim.worldsyntax import Entity, Property
from wallfollow.sim.worldvalues import (
    MAX_COORDINATE_M,
    Units,
    Warnings,
    bitmap_path,
    compose,
    flag,
    integer,
    name_of,
    number,
    numbers,
    pose3,
    show,
    size3,
)

FLOORPLAN_TYPES = ("floorplan", "map")
DEFAULT_SIZE_M = (0.4, 0.4, 1.0)  # Stage's Size(): a model that gives no size
# Types whose Stage constructors set another size, and those that drop the default block (no body).
_TYPE_SIZE_M = {
    "ranger": (0.15, 0.15, 0.2),
    "laser": (0.15, 0.15, 0.2),
    "fiducial": (0.0, 0.0, 0.0),
    "camera": (0.1, 0.07, 0.05),
}
BODYLESS_TYPES = frozenset({"ranger", "laser", "fiducial", "blobfinder", "bumper", "sonar"})
NOT_MODELS = frozenset({"window", "gui", "sensor", "block"})  # GUI, ranger transducers, geometry
_UNIT_SQUARE = ((-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5))  # Stage's default block, z [0, 1]
_BOUNDARY_EPSILON = 0.01  # width of the rectangles `boundary 1` adds, in block units (Stage's)
_STAGE3_BLOCK_Z = (0.0, 1.0)  # a block without `z`: Stage 3's default (Stage 4 leaves it undefined)
_MAX_POINTS = 100_000

Point = tuple[float, float]


@dataclass(frozen=True)
class Placement:
    """A model's frame in the world: Stage's GetGlobalPose (x, y, z [m], yaw [deg])."""

    x_m: float
    y_m: float
    z_m: float
    yaw_deg: float


@dataclass(frozen=True)
class BlockSpec:
    """One block in world coordinates: its polygon [m] and its z range [m]."""

    points_m: tuple[Point, ...]
    z_m: tuple[float, float]


@dataclass(frozen=True)
class BitmapSpec:
    """A model's bitmap: its obstacle pixels' bounding box scaled to ``size_m`` and turned by ``yaw_deg``
    about ``centre_m``; every pixel is a block of height ``z_m``."""

    path: Path
    size_m: tuple[float, float]
    centre_m: Point
    yaw_deg: float
    z_m: tuple[float, float]
    boundary: bool  # `boundary 1`: thin walls along the box's edges
    where: str  # the `bitmap` property's line


@dataclass(frozen=True)
class ModelSpec:
    """One model of the world that is not a simulated robot (nor a part of one)."""

    kind: str  # the type name as written ("puck", "floorplan", "model")
    name: str
    where: str
    floorplan: bool  # a floorplan/map: Stage 4 lets robots through when it says obstacle_return 0
    obstacle_return: bool  # robots collide with it
    ranger_visible: bool  # rangers (lasers, sonars) see it
    blocks: tuple[BlockSpec, ...]
    bitmap: BitmapSpec | None
    no_body: str = ""  # why the model has no geometry ("" when it has some)


def in_ranger_layer(model: ModelSpec, z_m: tuple[float, float], height_m: float) -> bool:
    """Whether a ranger (the laser, the sonar) whose rays run at ``height_m`` [m] sees a block of ``model``
    spanning ``z_m`` (Stage's ray z test)."""
    return model.ranger_visible and z_m[0] <= height_m <= z_m[1]


def in_body_layer(
    model: ModelSpec, z_m: tuple[float, float], body_z_m: tuple[float, float], solid_floorplans: bool
) -> bool:
    """Whether a robot body spanning ``body_z_m`` collides with a block spanning ``z_m`` (Stage's overlap
    test); floorplans are solid whatever they say unless ``solid_floorplans`` is False (Stage 4)."""
    solid = model.obstacle_return or (model.floorplan and solid_floorplans)
    return solid and z_m[0] <= body_z_m[1] and z_m[1] >= body_z_m[0]


def child_placement(parent: Placement, parent_height_m: float, stacks: bool, local: Placement) -> Placement:
    """A child's frame: its pose composed with the parent's, on top of the parent when it stacks."""
    x_m, y_m, yaw_deg = compose(
        (parent.x_m, parent.y_m, parent.yaw_deg), (local.x_m, local.y_m, local.yaw_deg)
    )
    z_m = parent.z_m + local.z_m + (parent_height_m if stacks else 0.0)
    return Placement(x_m, y_m, z_m, yaw_deg)


def local_placement(entity: Entity, units: Units) -> Placement:
    """The model's ``pose`` relative to its parent."""
    return Placement(*pose3(entity, units))


def model_size(entity: Entity, units: Units) -> tuple[float, float, float]:
    """``size`` [m], or the default Stage gives the model's type."""
    return size3(entity, units, _TYPE_SIZE_M.get(entity.root, DEFAULT_SIZE_M))


class ModelBuilder:
    """Turns models into :class:`ModelSpec` s, warning once per kind of thing it cannot simulate."""

    def __init__(self, units: Units, warnings: Warnings) -> None:
        self.units = units
        self.warnings = warnings

    def tree(
        self,
        entity: Entity,
        placement: Placement,
        out: list[ModelSpec],
        size_m: tuple[float, float, float] | None = None,
    ) -> None:
        """``entity`` placed at ``placement`` and all the models nested in it, depth first; ``size_m``
        overrides the size of ``entity`` (not of its children)."""
        if entity.root in NOT_MODELS:
            return
        if entity.root not in _KNOWN_ROOTS:
            self.warnings.ignore_type(entity)
            return
        out.append(self.model(entity, placement, size_m))
        height_m = (size_m or model_size(entity, self.units))[2]
        stacks = flag(entity, "stack_children", True)
        for child in entity.children:
            self.tree(
                child, child_placement(placement, height_m, stacks, local_placement(child, self.units)), out
            )

    def model(
        self, entity: Entity, placement: Placement, size_m: tuple[float, float, float] | None = None
    ) -> ModelSpec:
        """One model's geometry and flags (its children not included); ``size_m`` overrides its size."""
        size_m = size_m if size_m is not None else model_size(entity, self.units)
        ox_m, oy_m, oz_m, oyaw_deg = pose3(entity, self.units, "origin")
        cx_m, cy_m, yaw_deg = compose(
            (placement.x_m, placement.y_m, placement.yaw_deg), (ox_m, oy_m, oyaw_deg)
        )
        body = Placement(cx_m, cy_m, placement.z_m + oz_m, yaw_deg)
        blocks: tuple[BlockSpec, ...] = ()
        bitmap = None
        no_body = ""
        if "bitmap" in entity.properties:
            bitmap = self.bitmap(entity, body, size_m)
            if entity.blocks:
                self.warnings.add(
                    f"model {entity.type_name!r} at {entity.where} has both a bitmap and blocks: "
                    "its blocks are not simulated"
                )
        else:
            blocks, no_body = self.blocks(entity, body, size_m)
        return ModelSpec(
            kind=entity.type_name,
            name=name_of(entity),
            where=entity.where,
            floorplan=entity.has_type(*FLOORPLAN_TYPES),
            obstacle_return=flag(entity, "obstacle_return", True),
            ranger_visible=_ranger_visible(entity),
            blocks=blocks,
            bitmap=bitmap,
            no_body=no_body,
        )

    def bitmap(self, entity: Entity, body: Placement, size_m: tuple[float, float, float]) -> BitmapSpec:
        """The model's bitmap, found relative to the file that names it."""
        prop = entity.properties["bitmap"]
        path = bitmap_path(prop)
        if not (size_m[0] > 0.0 and size_m[1] > 0.0):
            raise WallfollowError(
                f"model {entity.type_name!r} has a bitmap but a size of zero: give it size [x y z]",
                where=entity.where,
            )
        z_m = (body.z_m, body.z_m + size_m[2])
        boundary = flag(entity, "boundary", False)
        return BitmapSpec(
            path, (size_m[0], size_m[1]), (body.x_m, body.y_m), body.yaw_deg, z_m, boundary, prop.where
        )

    def blocks(
        self, entity: Entity, body: Placement, size_m: tuple[float, float, float]
    ) -> tuple[tuple[BlockSpec, ...], str]:
        """The model's blocks in world coordinates, and why there are none when there are none."""
        raw = [self.block_points(entity, props) for props in entity.blocks]
        if not raw:
            if entity.root in BODYLESS_TYPES:
                return (), f"a {entity.root} has no body"
            if flag(entity, "noblocks", False):
                return (), "noblocks 1"
            raw = [(_UNIT_SQUARE, (0.0, 1.0))]
        if flag(entity, "boundary", False):
            raw += _boundary_rects(raw)
        xs = [x for pts, _ in raw for x, _ in pts]
        ys = [y for pts, _ in raw for _, y in pts]
        width, height = max(xs) - min(xs), max(ys) - min(ys)
        top = max(0.0, *(z[1] for _, z in raw))
        if not (width > 0.0 and height > 0.0 and top > 0.0):
            self.warnings.add(
                f"model {entity.type_name!r} at {entity.where}: its blocks span no area or no height, "
                "so Stage cannot scale them to its size; not simulated"
            )
            return (), "blocks span no area or height"
        centre = ((max(xs) + min(xs)) / 2.0, (max(ys) + min(ys)) / 2.0)
        scale = (size_m[0] / width, size_m[1] / height, size_m[2] / top)
        return tuple(_place(pts, z, centre, scale, body, entity.where) for pts, z in raw), ""

    def block_points(
        self, entity: Entity, props: Mapping[str, Property]
    ) -> tuple[tuple[Point, ...], tuple[float, float]]:
        """A block's polygon and z range as written (block units, lengths converted to metres)."""
        count_prop = props.get("points")
        if count_prop is None:
            raise WallfollowError("a block needs points N and point[0] .. point[N-1]", entity.where)
        count = integer(count_prop)
        if not 1 <= count <= _MAX_POINTS:
            raise WallfollowError(
                f"points must be in [1, {_MAX_POINTS}], got {show(count_prop)}", count_prop.where
            )
        pts: list[Point] = []
        for i in range(count):
            prop = props.get(f"point[{i}]")
            if prop is None:
                raise WallfollowError(f"block has points {count} but no point[{i}] [x y]", count_prop.where)
            x, y = numbers(prop, (2,), "[x y]")
            pts.append((x * self.units.length_m, y * self.units.length_m))
        z = _STAGE3_BLOCK_Z
        z_prop = props.get("z")
        if z_prop is not None:
            lo, hi = numbers(z_prop, (2,), "[zmin zmax]")
            z = (lo * self.units.length_m, hi * self.units.length_m)
        return tuple(pts), z


_KNOWN_ROOTS = frozenset(
    {"model", "position", "ranger", "laser", "blobfinder", "fiducial", "gripper", "camera", "actuator",
     "bumper", "blinkenlight", "lightindicator", "floorplan", "map", "sonar", "ptz", "speech", "gps",
     "pioneer2dx", "pioneer3dx"}  # the Pioneers wallfollow knows even without Stage's pioneer.inc
)  # fmt: skip


def _ranger_visible(entity: Entity) -> bool:
    """Seen by lasers unless ``ranger_return`` < 0 (Stage 4; 0 is seen) or ``laser_return 0`` (Stage 3)."""
    ranger = entity.properties.get("ranger_return")
    if ranger is not None and number(ranger) < 0.0:
        return False
    laser = entity.properties.get("laser_return")
    return laser is None or number(laser) != 0.0


def _boundary_rects(
    raw: list[tuple[tuple[Point, ...], tuple[float, float]]],
) -> list[tuple[tuple[Point, ...], tuple[float, float]]]:
    """Stage's `boundary 1`: four thin rectangles along the edges of the blocks' bounding box."""
    xs = [x for pts, _ in raw for x, _ in pts]
    ys = [y for pts, _ in raw for _, y in pts]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    z = (0.0, max(zr[1] for _, zr in raw) - min(zr[0] for _, zr in raw))
    e = _BOUNDARY_EPSILON
    rects = ((x0, y0, x0 + e, y1), (x0, y0, x1, y0 + e), (x0, y1 - e, x1, y1), (x1 - e, y0, x1, y1))
    return [(((a, b), (c, b), (c, d), (a, d)), z) for a, b, c, d in rects]


def _place(
    pts: tuple[Point, ...],
    z: tuple[float, float],
    centre: Point,
    scale: tuple[float, float, float],
    body: Placement,
    where: str,
) -> BlockSpec:
    """Block units to world coordinates: centred, scaled to the size, turned and moved to the body."""
    rad = math.radians(body.yaw_deg)
    c, s = math.cos(rad), math.sin(rad)
    out: list[Point] = []
    for px, py in pts:
        mx, my = (px - centre[0]) * scale[0], (py - centre[1]) * scale[1]
        x, y = body.x_m + c * mx - s * my, body.y_m + s * mx + c * my
        if not (abs(x) <= MAX_COORDINATE_M and abs(y) <= MAX_COORDINATE_M):
            raise WallfollowError("a block lies out of range (check its points and the model's size)", where)
        out.append((x, y))
    return BlockSpec(tuple(out), (body.z_m + scale[2] * z[0], body.z_m + scale[2] * z[1]))
