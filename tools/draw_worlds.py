"""Draw the built-in wallfollow worlds into bitmaps and Stage world files.

The geometry of every built-in world lives here as data: axis-aligned obstacle rectangles (walls, solid
space outside the building, columns attached to walls), free-standing pillars, and the doors that are
left as gaps in the walls. :func:`draw` rasterises a world at exactly 0.02 m per pixel (one pixel is
one cell of the simulator's grid) into an 8-bit grayscale image, 0 = obstacle and 255 = free, row 0 at
the top (largest y). The outer walls touch the image edges, so the bounding box of the obstacle pixels
is the whole image and the Stage ``size`` of the floorplan is exactly pixels x 0.02 m.

How the worlds map to J. Hoare, "Learning a Wall Following Behavior using Sarsa(λ) Reinforcement
Learning":

* ``small_room`` - the first training stage, "a small, enclosed room" (Fig. 2): an L-shaped room of
  6 x 4 m with solid walls and no doors, so the robot meets both inner (concave) and outer (convex)
  corners while it learns with epsilon-greedy exploration.
* ``office`` - the "normal environment" of the second, greedy training stage (Figs. 4 and 5): a
  20 x 14 m building with a 2.2 m main corridor. A 1.6 m passage leads from it, between two solid
  blocks, to a narrow 1.6 m hallway along the top wall (where the paper's robot oscillates) that ends
  in 1.2 m doors into the two top rooms; further rooms hang off a 2.2 m side corridor. All walls hang
  together (the free space has no loops), so a left-wall follower that starts on any wall passes
  through every door and every room.
* ``hospital`` - the "less structured" test environment (Fig. 6), in the spirit of Stage's
  hospital section but with its own geometry: a 40 x 18 m floor with two long corridors joined by a
  lobby with pillars, many rooms behind small 0.9 m doors, alcoves, columns, a suite, a bathroom inside
  a room, and a cut-away corner of the building.

Run ``python tools/draw_worlds.py [--out DIR]`` to rewrite ``NAME.png`` and ``NAME.world`` for every
world (default: ``src/wallfollow/sim/worlds``). The output is deterministic.
"""

from __future__ import annotations

import argparse
import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from PIL import Image

RESOLUTION_M = 0.02
"""Edge length of one pixel (one simulator grid cell)."""

OUTER_WALL_M = 0.2
"""Thickness of the building's outer walls."""

INNER_WALL_M = 0.12
"""Thickness of interior walls."""

FREE = 255
OBSTACLE = 0

WORLDS_DIR = Path(__file__).resolve().parents[1] / "src" / "wallfollow" / "sim" / "worlds"

Rect = tuple[float, float, float, float]
"""An axis-aligned rectangle ``(x0_m, y0_m, x1_m, y1_m)`` in map coordinates (origin bottom-left)."""


@dataclass(frozen=True)
class Door:
    """A gap left in a wall: its clear opening is ``width_m`` wide, centred on ``(x_m, y_m)``.

    ``along_x`` is True for a gap in a horizontal wall (the opening spans x) and False for a gap in a
    vertical wall. The centre lies inside the wall's thickness, so scanning the bitmap from it along the
    wall meets wall pixels exactly at the door's jambs.
    """

    x_m: float
    y_m: float
    width_m: float
    along_x: bool


@dataclass(frozen=True)
class World:
    """The geometry of one built-in world plus the robot's start pose.

    Coordinates are map coordinates in metres with the origin at the bottom-left image corner; the
    Stage world centres the map, so world coordinates are map coordinates minus half the size.
    """

    name: str
    description: str
    width_m: float
    height_m: float
    obstacles: tuple[Rect, ...]
    """Walls, solid space outside the building and columns attached to walls."""
    pillars: tuple[Rect, ...]
    """Free-standing pillars (obstacles not connected to any wall)."""
    doors: tuple[Door, ...]
    robot_pose: tuple[float, float, float]
    """Start pose ``(x_m, y_m, yaw_deg)`` in map coordinates: a wall on the robot's left at 0.75 m."""
    narrow_hallway_m: tuple[float, float] | None = None
    """A point inside the narrow top hallway (office only), to measure its clear width."""

    @property
    def robot_world_pose(self) -> tuple[float, float, float]:
        """Start pose ``(x_m, y_m, yaw_deg)`` in Stage world coordinates (map centred on the origin)."""
        x_m, y_m, yaw_deg = self.robot_pose
        return (x_m - self.width_m / 2.0, y_m - self.height_m / 2.0, yaw_deg)


class _Builder:
    """Collects the rectangles and doors of one world while its walls are laid out."""

    def __init__(self, width_m: float, height_m: float) -> None:
        self.width_m = width_m
        self.height_m = height_m
        self.obstacles: list[Rect] = []
        self.pillars: list[Rect] = []
        self.doors: list[Door] = []

    def outer_walls(self) -> None:
        """Four outer walls along the image edges."""
        w_m, h_m, t_m = self.width_m, self.height_m, OUTER_WALL_M
        self.block(0.0, 0.0, w_m, t_m)
        self.block(0.0, h_m - t_m, w_m, h_m)
        self.block(0.0, 0.0, t_m, h_m)
        self.block(w_m - t_m, 0.0, w_m, h_m)

    def block(self, x0_m: float, y0_m: float, x1_m: float, y1_m: float) -> None:
        """A solid obstacle rectangle (wall piece, attached column or space outside the building)."""
        self.obstacles.append((x0_m, y0_m, x1_m, y1_m))

    def pillar(self, cx_m: float, cy_m: float, side_m: float = 0.4) -> None:
        """A free-standing square pillar centred on ``(cx_m, cy_m)``."""
        half_m = side_m / 2.0
        self.pillars.append((cx_m - half_m, cy_m - half_m, cx_m + half_m, cy_m + half_m))

    def hwall(
        self,
        y0_m: float,
        x0_m: float,
        x1_m: float,
        doors: Sequence[tuple[float, float]] = (),
        openings: Sequence[tuple[float, float]] = (),
        thick_m: float = INNER_WALL_M,
    ) -> None:
        """A horizontal wall over ``y0_m..y0_m+thick_m`` from ``x0_m`` to ``x1_m``.

        ``doors`` and ``openings`` are ``(start_x_m, width_m)`` gaps; only doors are recorded as
        :class:`Door` (an opening is e.g. the mouth of an alcove).
        """
        gaps = sorted([(s_m, w_m, True) for s_m, w_m in doors] + [(s_m, w_m, False) for s_m, w_m in openings])
        x_m = x0_m
        for start_m, width_m, is_door in gaps:
            if start_m > x_m:
                self.block(x_m, y0_m, start_m, y0_m + thick_m)
            if is_door:
                self.doors.append(Door(start_m + width_m / 2.0, y0_m + thick_m / 2.0, width_m, True))
            x_m = start_m + width_m
        if x1_m > x_m:
            self.block(x_m, y0_m, x1_m, y0_m + thick_m)

    def vwall(
        self,
        x0_m: float,
        y0_m: float,
        y1_m: float,
        doors: Sequence[tuple[float, float]] = (),
        thick_m: float = INNER_WALL_M,
    ) -> None:
        """A vertical wall over ``x0_m..x0_m+thick_m`` from ``y0_m`` to ``y1_m``; ``doors`` are
        ``(start_y_m, width_m)`` gaps."""
        y_m = y0_m
        for start_m, width_m in sorted(doors):
            if start_m > y_m:
                self.block(x0_m, y_m, x0_m + thick_m, start_m)
            self.doors.append(Door(x0_m + thick_m / 2.0, start_m + width_m / 2.0, width_m, False))
            y_m = start_m + width_m
        if y1_m > y_m:
            self.block(x0_m, y_m, x0_m + thick_m, y1_m)

    def alcove_down(self, x0_m: float, x1_m: float, y_top_m: float, depth_m: float) -> None:
        """A recess of clear width ``x0_m..x1_m`` going ``depth_m`` down from a wall whose lower face
        is at ``y_top_m`` (the caller leaves the matching gap in that wall)."""
        t_m = INNER_WALL_M
        y_back_m = y_top_m - depth_m
        self.block(x0_m - t_m, y_back_m - t_m, x1_m + t_m, y_back_m)
        self.block(x0_m - t_m, y_back_m, x0_m, y_top_m)
        self.block(x1_m, y_back_m, x1_m + t_m, y_top_m)

    def alcove_up(self, x0_m: float, x1_m: float, y_bottom_m: float, depth_m: float) -> None:
        """A recess of clear width ``x0_m..x1_m`` going ``depth_m`` up from a wall whose upper face is
        at ``y_bottom_m`` (the caller leaves the matching gap in that wall)."""
        t_m = INNER_WALL_M
        y_back_m = y_bottom_m + depth_m
        self.block(x0_m - t_m, y_back_m, x1_m + t_m, y_back_m + t_m)
        self.block(x0_m - t_m, y_bottom_m, x0_m, y_back_m)
        self.block(x1_m, y_bottom_m, x1_m + t_m, y_back_m)

    def build(
        self,
        name: str,
        description: str,
        robot_pose: tuple[float, float, float],
        narrow_hallway_m: tuple[float, float] | None = None,
    ) -> World:
        """Freeze the collected geometry into a :class:`World`."""
        return World(
            name=name,
            description=description,
            width_m=self.width_m,
            height_m=self.height_m,
            obstacles=tuple(self.obstacles),
            pillars=tuple(self.pillars),
            doors=tuple(self.doors),
            robot_pose=robot_pose,
            narrow_hallway_m=narrow_hallway_m,
        )


def _small_room() -> World:
    """L-shaped 6 x 4 m room without doors; the top-right 2.6 x 1.8 m is solid (outside the room)."""
    b = _Builder(6.0, 4.0)
    b.outer_walls()
    # The notch that turns the rectangle into an L: its left and bottom faces are the room's inner walls.
    b.block(3.4, 2.2, 6.0, 4.0)
    # Along the bottom wall, heading west (180°): the bottom wall is on the left, 0.75 m from the centre.
    return b.build("small_room", "L-shaped small enclosed room (first training stage)", (3.0, 0.95, 180.0))


def _office() -> World:
    """20 x 14 m office: main corridor, two top rooms joined by a narrow top hallway, rooms below."""
    b = _Builder(20.0, 14.0)
    b.outer_walls()
    t_m = INNER_WALL_M
    # Main corridor, clear y 8.0..10.2 (2.2 m), over the whole width.
    b.hwall(10.2, 0.2, 19.8, openings=[(9.2, 1.6)])  # opening: mouth of the passage to the hallway
    b.hwall(7.88, 0.2, 8.9, doors=[(4.0, 1.2)])  # door to room E
    b.hwall(7.88, 11.1, 19.8)
    # Top band (y 10.32..13.8): room A (left) and room B (right), entered through doors from the
    # narrow hallway that runs along the top wall between them (clear y 12.2..13.8, 1.6 m). A 1.6 m
    # passage (x 9.2..10.8) leads up to the hallway from the corridor between two solid blocks
    # (stairwells and shafts, no free space inside).
    b.vwall(6.5, 10.32, 13.8, doors=[(12.4, 1.2)])  # room A / hallway
    b.vwall(13.38, 10.32, 13.8, doors=[(12.4, 1.2)])  # hallway / room B
    b.block(6.5, 10.2, 9.2, 12.2)
    b.block(10.8, 10.2, 13.5, 12.2)
    # Side corridor going down from the main corridor, clear x 8.9..11.1 (2.2 m).
    b.vwall(8.9 - t_m, 0.2, 7.88, doors=[(1.4, 1.2)])  # door to room D
    b.vwall(11.1, 0.2, 7.88, doors=[(1.2, 1.2), (5.6, 1.2)])  # doors to rooms G, F
    # Left block: room E (top, door to the main corridor) and U-shaped room D (bottom).
    b.hwall(4.0, 0.2, 8.78)
    b.vwall(4.0, 0.2, 2.2)  # partition stub in room D
    # Right block: room F (top, with a partition stub from the outer wall) and room G (bottom).
    b.hwall(3.5, 11.22, 19.8)
    b.hwall(5.7, 16.5, 19.8)  # partition stub in room F
    # In the main corridor heading east (0°) with the corridor's top wall on the left at 0.75 m.
    return b.build(
        "office",
        "office building with corridors, two top rooms and a narrow top hallway (second training stage)",
        (5.0, 9.45, 0.0),
        narrow_hallway_m=(8.0, 13.0),
    )


HOSPITAL_DOOR_M = 0.9  # the hospital's small doors


def _hospital() -> World:
    """40 x 18 m hospital floor: two long corridors, a pillared lobby, many rooms with 0.9 m doors."""
    b = _Builder(40.0, 18.0)
    b.outer_walls()
    # The building's bottom-left corner is cut away: solid space outside the building.
    b.block(0.0, 0.0, 7.12, 4.42)

    _hospital_top_and_corridor_1(b)
    _hospital_middle_and_lobby(b)
    _hospital_corridor_2_and_bottom(b)
    # In corridor 1 heading east (0°) with its top wall on the left at 0.75 m, between two doors.
    return b.build(
        "hospital",
        "hospital floor with long corridors, small doors, alcoves and pillars (test environment)",
        (3.4, 13.33, 0.0),
    )


def _hospital_top_and_corridor_1(b: _Builder) -> None:
    """The top row of rooms, corridor 1 below them and its alcove."""
    door_m = HOSPITAL_DOOR_M
    # Top row of rooms, clear y 14.2..17.8, doors into corridor 1 below.
    top_partitions_m = [5.0, 9.0, 13.0, 17.5, 22.5, 27.0, 31.0, 35.0]
    for x_m in top_partitions_m:
        b.vwall(x_m, 14.2, 17.8)
    b.vwall(24.7, 15.8, 17.8)  # partition stub: U-shaped ward opposite the lobby
    b.hwall(
        14.08,
        0.2,
        39.8,
        doors=[(n_m, door_m) for n_m in [1.2, 7.6, 10.0, 15.6, 19.5, 23.4, 29.5, 33.6, 37.0]],
    )
    # Columns standing out 0.3 m from corridor 1's top wall where partitions meet it.
    for x_m in [5.0, 13.0, 27.0, 35.0]:
        b.block(x_m - 0.1, 14.08 - 0.3, x_m + 0.22, 14.08)

    # Corridor 1, clear y 11.8..14.08; its bottom wall is open over the lobby (x 17.0..23.0).
    b.hwall(
        11.68,
        0.2,
        17.0,
        doors=[(2.0, door_m), (6.0, door_m), (10.3, door_m), (15.9, door_m)],
        openings=[(14.0, 1.6)],
    )
    b.alcove_down(14.0, 15.6, 11.68, 0.6)
    # No corridor door for room x 31.62..35.88: it is the inner room of a suite (see the spine below).
    b.hwall(11.68, 23.0, 39.8, doors=[(24.0, door_m), (29.0, door_m)])


def _hospital_middle_and_lobby(b: _Builder) -> None:
    """The two middle blocks of rooms either side of the pillared lobby."""
    t_m = INNER_WALL_M
    door_m = HOSPITAL_DOOR_M
    # Middle-left block (x 0.2..17.0): upper rooms off corridor 1, lower rooms off corridor 2.
    b.vwall(17.0 - t_m, 6.72, 11.68)  # lobby's left wall
    b.hwall(9.2, 0.2, 16.88)  # spine between the two rows of rooms
    for x_m in [4.0, 8.5, 12.5]:
        b.vwall(x_m, 9.32, 11.68)
    for x_m in [3.5, 7.5, 12.0]:
        b.vwall(x_m, 6.72, 9.2)
    # Middle-right block (x 23.0..39.8); the rightmost room spans both rows (a day room with pillars).
    b.vwall(23.0, 6.72, 11.68)  # lobby's right wall
    # Spine with the suite's connecting door: inner room x 31.62..35.88 above, outer room below.
    b.hwall(9.2, 23.12, 35.88, doors=[(34.0, door_m)])
    for x_m in [27.0, 31.5]:
        b.vwall(x_m, 9.32, 11.68)
    for x_m in [27.5, 32.0]:
        b.vwall(x_m, 6.72, 9.2)
    b.vwall(35.88, 6.72, 11.68)
    b.pillar(37.8, 8.3)
    b.pillar(37.8, 10.1)

    # Lobby (x 17.0..23.0, y 6.6..11.8) joining the corridors, with four pillars.
    for cx_m in [18.5, 21.5]:
        for cy_m in [8.2, 10.2]:
            b.pillar(cx_m, cy_m)


def _hospital_corridor_2_and_bottom(b: _Builder) -> None:
    """Corridor 2, the bottom row of rooms and the bathroom."""
    door_m = HOSPITAL_DOOR_M
    # Corridor 2, clear y 4.42..6.6; open over the lobby.
    b.hwall(6.6, 0.2, 17.0, doors=[(1.5, door_m), (5.0, door_m), (9.5, door_m), (14.0, door_m)])
    b.hwall(
        6.6,
        23.0,
        39.8,
        doors=[(25.6, door_m), (30.6, door_m), (34.2, door_m), (37.0, door_m)],
        openings=[(28.8, 1.6)],
    )
    b.alcove_up(28.8, 30.4, 6.72, 0.6)
    b.hwall(
        4.3,
        7.12,
        39.8,
        doors=[(n_m, door_m) for n_m in [8.0, 12.5, 16.0, 22.5, 24.6, 29.0, 33.0, 37.0]],
        openings=[(20.0, 1.6)],
    )
    b.alcove_down(20.0, 21.6, 4.3, 0.6)
    # Bottom rooms (x 7.12..39.8, y 0.2..4.3); the alcove takes a corner of room x 19.62..24.0.
    for x_m in [11.0, 15.0, 19.5, 24.0, 28.0, 32.0, 36.0]:
        b.vwall(x_m, 0.2, 4.3)
    # A bathroom in the bottom-right corner of room x 24.12..28.0, entered from that room.
    b.hwall(1.8, 26.38, 28.0)
    b.vwall(26.38, 0.2, 1.8, doors=[(0.6, door_m)])


WORLDS: dict[str, World] = {w.name: w for w in (_small_room(), _office(), _hospital())}
"""The built-in worlds by name."""


def _px(value_m: float) -> int:
    """Convert a length to whole pixels, refusing lengths that are not on the 0.02 m grid."""
    px = round(value_m / RESOLUTION_M)
    if not math.isclose(px * RESOLUTION_M, value_m, abs_tol=1e-6):
        raise ValueError(f"{value_m} m is not a multiple of {RESOLUTION_M} m")
    return px


def _fill(img: npt.NDArray[np.uint8], rect: Rect, value: int) -> None:
    """Paint a map-coordinate rectangle into the image (row 0 is the top, i.e. the largest y)."""
    x0_m, y0_m, x1_m, y1_m = rect
    height_px = img.shape[0]
    c0, c1 = _px(x0_m), _px(x1_m)
    r0, r1 = height_px - _px(y1_m), height_px - _px(y0_m)
    if not (0 <= c0 < c1 <= img.shape[1] and 0 <= r0 < r1 <= height_px):
        raise ValueError(f"rectangle {rect} is empty or outside the map")
    img[r0:r1, c0:c1] = value


def draw(name: str) -> npt.NDArray[np.uint8]:
    """Rasterise the named world: uint8 H x W image, 0 = obstacle, 255 = free, 0.02 m per pixel."""
    world = WORLDS[name]
    img = np.full((_px(world.height_m), _px(world.width_m)), FREE, dtype=np.uint8)
    for rect in world.obstacles + world.pillars:
        _fill(img, rect, OBSTACLE)
    return img


def encode_png(img: npt.NDArray[np.uint8]) -> bytes:
    """Encode a grayscale image as PNG bytes, deterministically (no metadata, fixed compression)."""
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG", compress_level=9)
    return buf.getvalue()


def world_file_text(world: World) -> str:
    """The Stage 4 worldfile for a world: floorplan bitmap centred on the origin plus the robot."""
    height_px, width_px = _px(world.height_m), _px(world.width_m)
    size_w_m, size_h_m = width_px * RESOLUTION_M, height_px * RESOLUTION_M
    scale_px_per_m = math.floor(min(1000.0 / size_w_m, 700.0 / size_h_m))
    window_w_px = math.ceil(size_w_m * scale_px_per_m) + 60
    window_h_px = math.ceil(size_h_m * scale_px_per_m) + 60
    x_m, y_m, yaw_deg = world.robot_world_pose
    return f"""# {world.name}.world - {world.description}
# Written by tools/draw_worlds.py from its geometry data; rerun the tool rather than editing by hand.

include "wallfollow.inc"

resolution {RESOLUTION_M}
interval_sim 100
paused 0

window
(
  size [ {window_w_px} {window_h_px} ]
  scale {scale_px_per_m:.1f}
  center [ 0 0 ]
  rotate [ 0 0 ]
  show_data 1
)

floorplan
(
  name "{world.name}"
  bitmap "{world.name}.png"
  size [ {size_w_m:.3f} {size_h_m:.3f} 0.5 ]
  pose [ 0 0 0 0 ]
)

pioneer3dx
(
  name "robot"
  pose [ {x_m:.3f} {y_m:.3f} 0 {yaw_deg:.1f} ]
  sicklaser( pose [ 0 0 0 45 ] )
)
"""


def doors_json(world: World) -> str:
    """The world's doors in world coordinates [m] (the map is centred on the origin), as JSON.

    Shipped beside the world as package data, so evaluation can tell when a robot passes a door without
    this tool (which a pip install does not have).
    """
    doors = [
        {
            "x_m": round(d.x_m - world.width_m / 2, 6),
            "y_m": round(d.y_m - world.height_m / 2, 6),
            "width_m": d.width_m,
            "along_x": d.along_x,
        }
        for d in world.doors
    ]
    return json.dumps({"world": world.name, "doors": doors}, indent=1) + "\n"


def write_all(out_dir: Path) -> list[Path]:
    """Write ``NAME.png``, ``NAME.world`` and ``NAME.doors.json`` of every built-in world to ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for name, world in WORLDS.items():
        png_path = out_dir / f"{name}.png"
        png_path.write_bytes(encode_png(draw(name)))
        world_path = out_dir / f"{name}.world"
        world_path.write_text(world_file_text(world), encoding="utf-8")
        doors_path = out_dir / f"{name}.doors.json"
        doors_path.write_text(doors_json(world), encoding="utf-8")
        written += [png_path, world_path, doors_path]
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point: rewrite the built-in world bitmaps and world files."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--out", type=Path, default=WORLDS_DIR, help="output directory")
    args = parser.parse_args(argv)
    for path in write_all(args.out):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
