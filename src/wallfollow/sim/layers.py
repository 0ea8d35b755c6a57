"""The occupancy layers a Stage world makes: what the laser sees, what the sonar sees and what the robot's
body hits.

Each model's blocks (or bitmap) go into a ranger's layer (the laser's, the sonar's) when rangers see the model
and the block's z range holds that ranger's height, and into the body layer when the model stops robots and
the block's z range overlaps the body's: a table's top is above a Pioneer's laser, its legs are not; another
Pioneer's 0.22 m body is below the laser (0.23 m or more) and in the way of the sonar (0.2 m). The layers
share one frame on Stage's cell lattice. The report says, per model kind, how many models went into each
layer and why the others went into none.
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
from wallfollow.sim.stage_models import ModelSpec, in_body_layer, in_ranger_layer
from wallfollow.sim.worldfile import WorldSpec

BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class Layers:
    """A world's laser, sonar and body layers on one frame, and what went where.

    Attributes:
        laser: obstacles the laser sees.
        sonar: obstacles the sonar sees (the same object as ``laser`` when they agree).
        body: obstacles the robot's body collides with (the same object as ``laser`` when they agree).
        outside: cells of Stage ``boundary`` walls, which close a map's box but not a building.
        report: per model kind: ``models``, ``laser``, ``sonar`` and ``collision`` counts, ``skipped``
            {reason: count}.
    """

    laser: OccupancyGrid
    sonar: OccupancyGrid
    body: OccupancyGrid
    outside: BoolArray
    report: dict[str, dict[str, Any]]


@dataclass
class _Builder:
    res: float
    laser_height_m: float
    sonar_height_m: float
    body_z_m: tuple[float, float]
    solid_floorplans: bool
    laser: CellSet = field(default_factory=CellSet)
    sonar: CellSet = field(default_factory=CellSet)
    body: CellSet = field(default_factory=CellSet)
    outside: CellSet = field(default_factory=CellSet)
    sonar_differs: bool = False  # some block went into one ranger layer and not the other
    report: dict[str, dict[str, Any]] = field(default_factory=dict)
    pixels: dict[Path, BoolArray] = field(default_factory=dict)

    def add(self, model: ModelSpec) -> None:
        entry = self.report.setdefault(
            model.kind, {"models": 0, "laser": 0, "sonar": 0, "collision": 0, "skipped": {}}
        )
        entry["models"] += 1
        seen = heard = hit = False
        z_ranges: list[tuple[float, float]] = []
        if model.bitmap is not None:
            seen, heard, hit = self.bitmap(model, z_ranges)
        for block in model.blocks:
            z_ranges.append(block.z_m)
            in_laser, in_sonar, in_body = self.layers_of(model, block.z_m)
            if in_laser or in_sonar or in_body:
                ix, iy = polygon_cells(np.asarray(block.points_m), self.res)
                for inside, cells in ((in_laser, self.laser), (in_sonar, self.sonar), (in_body, self.body)):
                    if inside:
                        cells.add_cells(ix, iy)
            seen, heard, hit = seen or in_laser, heard or in_sonar, hit or in_body
        entry["laser"] += int(seen)
        entry["sonar"] += int(heard)
        entry["collision"] += int(hit)
        if not (seen or heard or hit):
            reason = self.why_skipped(model, z_ranges)
            entry["skipped"][reason] = entry["skipped"].get(reason, 0) + 1

    def layers_of(self, model: ModelSpec, z_m: tuple[float, float]) -> tuple[bool, bool, bool]:
        """Whether a block of ``model`` spanning ``z_m`` goes into the laser, sonar and body layers."""
        in_laser = in_ranger_layer(model, z_m, self.laser_height_m)
        in_sonar = in_ranger_layer(model, z_m, self.sonar_height_m)
        self.sonar_differs = self.sonar_differs or in_sonar != in_laser
        return in_laser, in_sonar, in_body_layer(model, z_m, self.body_z_m, self.solid_floorplans)

    def bitmap(self, model: ModelSpec, z_ranges: list[tuple[float, float]]) -> tuple[bool, bool, bool]:
        bitmap = model.bitmap
        assert bitmap is not None
        if bitmap.path not in self.pixels:
            self.pixels[bitmap.path] = crop_to_obstacles(load_obstacle_pixels(bitmap.path, bitmap.where))
        obstacle = self.pixels[bitmap.path]
        if not obstacle.any():
            return False, False, False
        z_ranges.append(bitmap.z_m)
        in_laser, in_sonar, in_body = self.layers_of(model, bitmap.z_m)
        if not (in_laser or in_sonar or in_body):
            return False, False, False
        cells = bitmap_cells(obstacle, bitmap.size_m, bitmap.centre_m, bitmap.yaw_deg, self.res)
        if bitmap.boundary:
            walls = boundary_cells(obstacle.shape, bitmap.size_m, bitmap.centre_m, bitmap.yaw_deg, self.res)
            cells.patches += walls.patches
            self.outside.patches += walls.patches
        for inside, layer in ((in_laser, self.laser), (in_sonar, self.sonar), (in_body, self.body)):
            if inside:
                layer.patches += cells.patches
        return in_laser, in_sonar, in_body

    def why_skipped(self, model: ModelSpec, z_ranges: list[tuple[float, float]]) -> str:
        """Why a model went into no layer, in words that group like models together."""
        if model.no_body:
            return f"no body ({model.no_body})"
        if not z_ranges:
            return "its bitmap has no obstacle pixel"
        lo, hi = min(z[0] for z in z_ranges), max(z[1] for z in z_ranges)
        if model.ranger_visible:
            h, hs = self.laser_height_m, self.sonar_height_m
            side, sonar_side = _side(lo, hi, h, h), _side(lo, hi, hs, hs)
            laser = f"{side} the laser at {h:.3g} m"
            if hs != h:
                laser += " and" if sonar_side == side else f", {sonar_side}"
                laser += f" the sonar at {hs:.3g} m"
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
    """Rasterise every model of a Stage world into the laser, sonar and body layers.

    Args:
        spec: the interpreted world.
        solid_floorplans: floorplans stop robots even where they say ``obstacle_return 0`` (the Stage of
            the paper); False is Stage 4's behaviour.

    Raises:
        WallfollowError: nothing in the world has a body to rasterise, or a bitmap cannot be read.
    """
    builder = _Builder(
        spec.resolution_m, spec.laser_height_m, spec.sonar_height_m, spec.body_z_m, solid_floorplans
    )
    for model in spec.models:
        try:
            builder.add(model)
        except WallfollowError as exc:
            raise WallfollowError(exc.message, exc.where or model.where) from None
    frame = union_bounds(builder.laser.bounds(), builder.body.bounds(), builder.sonar.bounds())
    if frame is None:
        raise WallfollowError(
            "the world has nothing to build a map from: no floorplan bitmap and no model that the laser "
            "or the sonar sees or the robot hits",
            str(spec.path),
        )
    origin = (frame[0] * spec.resolution_m, frame[1] * spec.resolution_m)
    try:
        laser_cells = builder.laser.paint(frame)
    except WallfollowError as exc:
        raise WallfollowError(exc.message, str(spec.path)) from None
    laser = OccupancyGrid(laser_cells, spec.resolution_m, origin)
    sonar, body = laser, laser
    if builder.sonar_differs:  # else the sonar's cells are the laser's, painted from the same patches
        sonar_cells = builder.sonar.paint(frame)
        if not np.array_equal(laser_cells, sonar_cells):
            sonar = OccupancyGrid(sonar_cells, spec.resolution_m, origin)
    body_cells = builder.body.paint(frame)
    if not np.array_equal(laser_cells, body_cells):
        body = OccupancyGrid(body_cells, spec.resolution_m, origin)
    return Layers(laser, sonar, body, builder.outside.paint(frame), builder.report)
