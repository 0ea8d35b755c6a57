"""The two occupancy layers a Stage world makes: what the laser sees and what the robot's body hits.

Each model's blocks (or bitmap) go into the laser layer when lasers see the model and the block's z range
holds the laser's height, and into the body layer when the model stops robots and the block's z range
overlaps the body's: a table's top is above a Pioneer's laser, its legs are not. Both layers share one
frame on Stage's cell lattice. The report says, per model kind, how many models went into each layer and
why the others went into none.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.errors import WallfollowError
from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.raster import (
    CellSet,
    bitmap_cells,
    boundary_cells,
    crop_to_obstacles,
    load_obstacle_pixels,
    polygon_cells,
    union_bounds,
)
from wallfollow.sim.stage_models import ModelSpec, in_body_layer, in_laser_layer
from wallfollow.sim.worldfile import WorldSpec

BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class Layers:
    """A world's laser and body layers on one frame, and what went where.

    Attributes:
        laser: obstacles the laser sees.
        body: obstacles the robot's body collides with (the same object as ``laser`` when they agree).
        outside: cells of Stage ``boundary`` walls, which close a map's box but not a building.
        report: per model kind: ``models``, ``laser`` and ``collision`` counts, ``skipped`` {reason: count}.
    """

    laser: OccupancyGrid
    body: OccupancyGrid
    outside: BoolArray
    report: dict[str, dict[str, Any]]


@dataclass
class _Builder:
    res: float
    laser_height_m: float
    body_z_m: tuple[float, float]
    solid_floorplans: bool
    laser: CellSet = field(default_factory=CellSet)
    body: CellSet = field(default_factory=CellSet)
    outside: CellSet = field(default_factory=CellSet)
    report: dict[str, dict[str, Any]] = field(default_factory=dict)
    pixels: dict[Path, BoolArray] = field(default_factory=dict)

    def add(self, model: ModelSpec) -> None:
        entry = self.report.setdefault(model.kind, {"models": 0, "laser": 0, "collision": 0, "skipped": {}})
        entry["models"] += 1
        seen = hit = False
        z_ranges: list[tuple[float, float]] = []
        if model.bitmap is not None:
            seen, hit = self.bitmap(model, z_ranges)
        for block in model.blocks:
            z_ranges.append(block.z_m)
            in_laser = in_laser_layer(model, block.z_m, self.laser_height_m)
            in_body = in_body_layer(model, block.z_m, self.body_z_m, self.solid_floorplans)
            if in_laser or in_body:
                ix, iy = polygon_cells(np.asarray(block.points_m), self.res)
                if in_laser:
                    self.laser.add_cells(ix, iy)
                if in_body:
                    self.body.add_cells(ix, iy)
            seen, hit = seen or in_laser, hit or in_body
        entry["laser"] += int(seen)
        entry["collision"] += int(hit)
        if not (seen or hit):
            reason = self.why_skipped(model, z_ranges)
            entry["skipped"][reason] = entry["skipped"].get(reason, 0) + 1

    def bitmap(self, model: ModelSpec, z_ranges: list[tuple[float, float]]) -> tuple[bool, bool]:
        bitmap = model.bitmap
        assert bitmap is not None
        if bitmap.path not in self.pixels:
            self.pixels[bitmap.path] = crop_to_obstacles(load_obstacle_pixels(bitmap.path, bitmap.where))
        obstacle = self.pixels[bitmap.path]
        if not obstacle.any():
            return False, False
        z_ranges.append(bitmap.z_m)
        in_laser = in_laser_layer(model, bitmap.z_m, self.laser_height_m)
        in_body = in_body_layer(model, bitmap.z_m, self.body_z_m, self.solid_floorplans)
        if not (in_laser or in_body):
            return False, False
        cells = bitmap_cells(obstacle, bitmap.size_m, bitmap.centre_m, bitmap.yaw_deg, self.res)
        if bitmap.boundary:
            walls = boundary_cells(obstacle.shape, bitmap.size_m, bitmap.centre_m, bitmap.yaw_deg, self.res)
            cells.patches += walls.patches
            self.outside.patches += walls.patches
        if in_laser:
            self.laser.patches += cells.patches
        if in_body:
            self.body.patches += cells.patches
        return in_laser, in_body

    def why_skipped(self, model: ModelSpec, z_ranges: list[tuple[float, float]]) -> str:
        """Why a model went into neither layer, in words that group like models together."""
        if model.no_body:
            return f"no body ({model.no_body})"
        if not z_ranges:
            return "its bitmap has no obstacle pixel"
        lo, hi = min(z[0] for z in z_ranges), max(z[1] for z in z_ranges)
        if model.ranger_visible:
            h = self.laser_height_m
            laser = f"{_side(lo, hi, h, h)} the laser at {h:.3g} m"
        else:
            laser = "invisible to lasers"
        if model.obstacle_return or (model.floorplan and self.solid_floorplans):
            b0, b1 = self.body_z_m
            body = f"{_side(lo, hi, b0, b1)} the body at {b0:.3g}-{b1:.3g} m"
        else:
            body = "obstacle_return 0"
        return f"{laser}; {body}"


def _side(lo: float, hi: float, bottom: float, top: float) -> str:
    """Where blocks spanning ``lo``-``hi`` [m] lie that miss a height range."""
    if hi < bottom:
        return "below"
    if lo > top:
        return "above"
    return "between their blocks:"


def stage_layers(spec: WorldSpec, solid_floorplans: bool = True) -> Layers:
    """Rasterise every model of a Stage world into the laser and body layers.

    Args:
        spec: the interpreted world.
        solid_floorplans: floorplans stop robots even where they say ``obstacle_return 0`` (the Stage of
            the paper); False is Stage 4's behaviour.

    Raises:
        WallfollowError: nothing in the world has a body to rasterise, or a bitmap cannot be read.
    """
    builder = _Builder(spec.resolution_m, spec.laser_height_m, spec.body_z_m, solid_floorplans)
    for model in spec.models:
        try:
            builder.add(model)
        except WallfollowError as exc:
            raise WallfollowError(exc.message, exc.where or model.where) from None
    frame = union_bounds(builder.laser.bounds(), builder.body.bounds())
    if frame is None:
        raise WallfollowError(
            "the world has nothing to build a map from: no floorplan bitmap and no model that the laser "
            "sees or the robot hits",
            str(spec.path),
        )
    origin = (frame[0] * spec.resolution_m, frame[1] * spec.resolution_m)
    try:
        laser_cells = builder.laser.paint(frame)
    except WallfollowError as exc:
        raise WallfollowError(exc.message, str(spec.path)) from None
    body_cells = builder.body.paint(frame)
    laser = OccupancyGrid(laser_cells, spec.resolution_m, origin)
    same = np.array_equal(laser_cells, body_cells)
    body = laser if same else OccupancyGrid(body_cells, spec.resolution_m, origin)
    return Layers(laser, body, builder.outside.paint(frame), builder.report)
