"""A generated floor plan as files Stage and wallfollow both read: ``NAME.png`` (the bitmap, black = wall),
``NAME.world`` (a Stage 4 world placing it, with a Pioneer 3DX and its SICK laser) and ``NAME.doors.json``
(the doors, in the format of the built-in worlds').

The world file carries the model definitions of the built-in worlds' ``wallfollow.inc`` inline, so the
world and its bitmap are all Stage needs.
"""

from __future__ import annotations

import io
import json
import math
import os
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from wallfollow.errors import WallfollowError
from wallfollow.sim.floorplan import Floorplan
from wallfollow.sim.rooms import PIXEL_M

FREE_LEVEL, OBSTACLE_LEVEL = 255, 0


def encode_png(solid: NDArray[np.bool_]) -> bytes:
    """The obstacle pixels (row 0 the lowest y) as an 8-bit grayscale PNG, row 0 at the top; the same
    pixels give the same bytes."""
    img = np.where(solid[::-1], OBSTACLE_LEVEL, FREE_LEVEL).astype(np.uint8)
    buf = io.BytesIO()
    Image.fromarray(img, mode="L").save(buf, format="PNG", compress_level=9)
    return buf.getvalue()


def _models() -> str:
    """The built-in worlds' model definitions (floorplan, sicklaser, pioneer3dx)."""
    return resources.files("wallfollow").joinpath("sim", "worlds", "wallfollow.inc").read_text("utf-8")


def world_text(plan: Floorplan, name: str, description: str) -> str:
    """The Stage 4 worldfile: the bitmap ``NAME.png`` at its exact size on the cell lattice, and a robot."""
    w_m, h_m = plan.size_m
    cx_m, cy_m = plan.centre_m
    scale_px_per_m = max(1, math.floor(min(1000.0 / w_m, 700.0 / h_m)))
    x_m, y_m, yaw_deg = plan.robot_pose
    return f"""# {name}.world - {description}
# Written by wallfollow's floor-plan generator (wallfollow generate); regenerate rather than edit.

{_models()}
resolution {PIXEL_M}
interval_sim 100
paused 0

window
(
  size [ {math.ceil(w_m * scale_px_per_m) + 60} {math.ceil(h_m * scale_px_per_m) + 60} ]
  scale {scale_px_per_m:.1f}
  center [ 0 0 ]
  rotate [ 0 0 ]
  show_data 1
)

floorplan
(
  name "{name}"
  bitmap "{name}.png"
  size [ {w_m:.3f} {h_m:.3f} 0.5 ]
  pose [ {cx_m:.3f} {cy_m:.3f} 0 0 ]
)

pioneer3dx
(
  name "robot"
  pose [ {x_m:.3f} {y_m:.3f} 0 {yaw_deg:.1f} ]
  sicklaser( pose [ 0 0 0 45 ] )
)
"""


def doors_json(plan: Floorplan, name: str) -> str:
    """The plan's doors in world coordinates [m], as the built-in worlds' ``NAME.doors.json``."""
    doors = [
        {"x_m": round(d.x_m, 6), "y_m": round(d.y_m, 6), "width_m": round(d.width_m, 6), "along_x": d.along_x}
        for d in plan.doors
    ]
    return json.dumps({"world": name, "doors": doors}, indent=1) + "\n"


def write_floorplan(
    plan: Floorplan, out_dir: Path, name: str, description: str = "generated floor plan"
) -> Path:
    """Write ``NAME.png``, ``NAME.world`` and ``NAME.doors.json`` into ``out_dir``; returns the world's path.

    Each file is written to a temporary name and renamed into place, so a reader never sees half a map.
    """
    if not name or any(c in name for c in '/\\"') or name.startswith("."):
        raise WallfollowError(f"a floor plan name must be a plain file name, got {name!r}")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        files = {
            f"{name}.png": encode_png(plan.solid),
            f"{name}.doors.json": doors_json(plan, name).encode("utf-8"),
            f"{name}.world": world_text(plan, name, description).encode("utf-8"),  # last: it names the rest
        }
        for filename, data in files.items():
            tmp = out_dir / f".{filename}.tmp"
            tmp.write_bytes(data)
            os.replace(tmp, out_dir / filename)
    except OSError as exc:
        raise WallfollowError(f"cannot write the floor plan: {exc}", str(out_dir)) from None
    return out_dir / f"{name}.world"
