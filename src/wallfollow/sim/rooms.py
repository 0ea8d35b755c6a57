"""The floor-plan generator's drawing board: boxes in whole pixels, a canvas to carve them, and what a room
holds (doors, an alcove, a wall end, pillars, furniture), placed so that no gap narrower than
``CLEAR_M`` opens between two obstacles unless they touch.

Everything here works in pixels of the generator's canvas (``PIXEL_M`` each, Stage's default cell), in
map coordinates: x to the right, y up, ``solid[y, x]``; a box is half-open, ``x0 <= x < x1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

PIXEL_M = 0.02  # one pixel of the canvas, one cell of the simulator's grid [m]
CLEAR_M = 1.0  # free space kept between any two things placed in a room, or between one and a wall [m]
DOOR_ZONE_M = 1.2  # how far in front of a door nothing is placed [m]
DOOR_M = (0.8, 1.6)  # clear width of a door [m]
DOOR_EDGE_M = 0.15  # a door's jamb at least this far from the room's corner [m]
SIDES = ("S", "N", "W", "E")


def px(length_m: float) -> int:
    """A length [m] in whole pixels."""
    return round(length_m / PIXEL_M)


def draw_px(rng: np.random.Generator, lo_m: float, hi_m: float) -> int:
    """A whole number of pixels uniform over [lo_m, hi_m]."""
    return int(rng.integers(px(lo_m), px(hi_m) + 1))


@dataclass(frozen=True)
class Box:
    """An axis-aligned rectangle of pixels, ``x0 <= x < x1``, ``y0 <= y < y1``."""

    x0: int
    y0: int
    x1: int
    y1: int

    @property
    def w(self) -> int:
        return self.x1 - self.x0

    @property
    def h(self) -> int:
        return self.y1 - self.y0

    def overlaps(self, other: Box) -> bool:
        return self.x0 < other.x1 and other.x0 < self.x1 and self.y0 < other.y1 and other.y0 < self.y1

    def within(self, other: Box) -> bool:
        return other.x0 <= self.x0 and self.x1 <= other.x1 and other.y0 <= self.y0 and self.y1 <= other.y1

    def distance(self, other: Box) -> float:
        """Euclidean distance [pixels] between the two boxes (0 when they touch or overlap)."""
        dx = max(other.x0 - self.x1, self.x0 - other.x1, 0)
        dy = max(other.y0 - self.y1, self.y0 - other.y1, 0)
        return math.hypot(dx, dy)

    def wall_gaps(self, inner: Box) -> tuple[int, int, int, int]:
        """Free pixels between ``inner`` and this box's S, N, W and E sides."""
        return (inner.y0 - self.y0, self.y1 - inner.y1, inner.x0 - self.x0, self.x1 - inner.x1)


class Canvas:
    """The building's pixels, solid until carved: rooms and corridors are cut out, obstacles painted back."""

    def __init__(self, width_px: int, height_px: int) -> None:
        self.solid: NDArray[np.bool_] = np.ones((height_px, width_px), dtype=np.bool_)

    def carve(self, box: Box) -> None:
        self.solid[box.y0 : box.y1, box.x0 : box.x1] = False

    def fill(self, box: Box) -> None:
        self.solid[box.y0 : box.y1, box.x0 : box.x1] = True

    def disc(self, box: Box) -> None:
        """The disc inscribed in a square box: pixels whose centres lie within its radius."""
        r = box.w / 2.0
        yy, xx = np.mgrid[box.y0 : box.y1, box.x0 : box.x1]
        inside = np.hypot(xx + 0.5 - (box.x0 + r), yy + 0.5 - (box.y0 + r)) <= r
        self.solid[box.y0 : box.y1, box.x0 : box.x1] |= inside


@dataclass(frozen=True)
class Opening:
    """A gap cut through a wall: ``box`` spans the wall's thickness; ``along_x``: the wall is horizontal."""

    box: Box
    along_x: bool
    door: bool  # a door (0.8-1.6 m); otherwise the mouth of an alcove or a lobby


@dataclass
class Room:
    """A room's clear rectangle and what it knows of its surroundings.

    Attributes:
        box: the clear floor before anything is placed in it.
        exits: sides with a corridor right behind the wall, and that wall's thickness [pixels].
        lobby: open to a corridor, holding a grid of pillars and nothing else.
        items: footprints placed in the room (kept ``CLEAR_M`` apart).
        zones: floor kept free (in front of doors).
        openings: gaps cut in the room's walls.
    """

    box: Box
    exits: dict[str, int] = field(default_factory=dict)
    lobby: bool = False
    items: list[Box] = field(default_factory=list)
    zones: list[Box] = field(default_factory=list)
    openings: list[Opening] = field(default_factory=list)

    def fits(self, b: Box) -> bool:
        """Whether ``b`` can be placed: inside the room, flush with or ``CLEAR_M`` from each wall, that far
        from every other item, and clear of the door zones."""
        clear = px(CLEAR_M)
        if not b.within(self.box) or any(0 < g < clear for g in self.box.wall_gaps(b)):
            return False
        if any(b.distance(item) < clear for item in self.items):
            return False
        return not any(b.overlaps(z) for z in self.zones)


def wall_gap(room: Box, side: str, wall_px: int, offset_px: int, width_px: int) -> Box:
    """The box of a gap ``width_px`` wide, ``offset_px`` along ``side`` of ``room``, through a wall
    ``wall_px`` thick."""
    if side == "S":
        return Box(room.x0 + offset_px, room.y0 - wall_px, room.x0 + offset_px + width_px, room.y0)
    if side == "N":
        return Box(room.x0 + offset_px, room.y1, room.x0 + offset_px + width_px, room.y1 + wall_px)
    if side == "W":
        return Box(room.x0 - wall_px, room.y0 + offset_px, room.x0, room.y0 + offset_px + width_px)
    return Box(room.x1, room.y0 + offset_px, room.x1 + wall_px, room.y0 + offset_px + width_px)


def zone_in_front(room: Box, gap: Box, side: str) -> Box:
    """Floor of ``room`` within ``DOOR_ZONE_M`` of a gap in its ``side`` wall and ``CLEAR_M`` either side."""
    depth, margin = px(DOOR_ZONE_M), px(CLEAR_M)
    if side == "S":
        z = Box(gap.x0 - margin, room.y0, gap.x1 + margin, room.y0 + depth)
    elif side == "N":
        z = Box(gap.x0 - margin, room.y1 - depth, gap.x1 + margin, room.y1)
    elif side == "W":
        z = Box(room.x0, gap.y0 - margin, room.x0 + depth, gap.y1 + margin)
    else:
        z = Box(room.x1 - depth, gap.y0 - margin, room.x1, gap.y1 + margin)
    return Box(max(z.x0, room.x0), max(z.y0, room.y0), min(z.x1, room.x1), min(z.y1, room.y1))


def side_length(room: Box, side: str) -> int:
    return room.w if side in ("S", "N") else room.h


def cut_door(
    canvas: Canvas, rng: np.random.Generator, room: Room, side: str, wall_px: int, beyond: Room | None = None
) -> Box | None:
    """Cut a door of 0.8-1.6 m at a random place of ``side``, clear of what the room (and the room
    ``beyond`` the wall, if any) holds and ``CLEAR_M`` from their other openings; returns its gap, or None
    if none fits."""
    length, edge, clear = side_length(room.box, side), px(DOOR_EDGE_M), px(CLEAR_M)
    width = min(draw_px(rng, *DOOR_M), length - 2 * edge)
    if width < px(DOOR_M[0]):
        return None
    sides = [(room, side)] + ([(beyond, opposite(side))] if beyond is not None else [])
    for _ in range(8):
        gap = wall_gap(room.box, side, wall_px, int(rng.integers(edge, length - edge - width + 1)), width)
        zones = [(r, zone_in_front(r.box, gap, s)) for r, s in sides]
        if all(
            not any(z.overlaps(item) for item in r.items)
            and all(gap.distance(o.box) >= clear for o in r.openings)
            for r, z in zones
        ):
            canvas.carve(gap)
            for r, z in zones:
                r.openings.append(Opening(gap, side in ("S", "N"), True))
                r.zones.append(z)
            return gap
    return None


def opposite(side: str) -> str:
    return {"S": "N", "N": "S", "W": "E", "E": "W"}[side]


# ---------------------------------------------------------------------------------------------------------
# what a room holds

ALCOVE_WIDTH_M = (1.0, 2.4)
ALCOVE_DEPTH_M = (0.3, 1.0)
STUB_LENGTH_M = (1.0, 3.0)
ROUND_PILLAR_M = (0.24, 0.6)  # diameter
SQUARE_PILLAR_M = (0.3, 0.6)  # side
FURNITURE_LENGTH_M = (0.6, 2.0)
FURNITURE_DEPTH_M = (0.4, 0.9)


@dataclass
class Contents:
    """What was placed, counted per kind, and the pillars as (box, round)."""

    counts: dict[str, int] = field(default_factory=dict)
    pillars: list[tuple[Box, bool]] = field(default_factory=list)

    def add(self, kind: str) -> None:
        self.counts[kind] = self.counts.get(kind, 0) + 1


def place_alcove(
    canvas: Canvas, rng: np.random.Generator, room: Room, side: str, partition_px: int, out: Contents
) -> bool:
    """A recess from the corridor on ``side`` into the room: its mouth cut through the corridor wall, its
    three walls ``partition_px`` thick painted into the room."""
    if side not in ("S", "N"):
        return False
    b, wall = room.box, room.exits[side]
    aw, ad, t = draw_px(rng, *ALCOVE_WIDTH_M), draw_px(rng, *ALCOVE_DEPTH_M), partition_px
    lo, hi, clear = b.x0 + t, b.x1 - t - aw, px(CLEAR_M)
    if hi < lo:
        return False
    where = rng.random()  # its side walls flush with the room's west or east wall, or CLEAR_M from both
    a = (
        lo
        if where < 0.25
        else hi
        if where < 0.5 or hi - lo < 2 * clear
        else int(rng.integers(lo + clear, hi - clear + 1))
    )
    if side == "S":
        notch, mouth = Box(a - t, b.y0, a + aw + t, b.y0 + ad + t), Box(a, b.y0 - wall, a + aw, b.y0 + ad)
    else:
        notch, mouth = Box(a - t, b.y1 - ad - t, a + aw + t, b.y1), Box(a, b.y1 - ad, a + aw, b.y1 + wall)
    if not room.fits(notch) or any(mouth.distance(o.box) < clear for o in room.openings):
        return False
    canvas.fill(notch)
    canvas.carve(mouth)
    room.items.append(notch)
    room.openings.append(Opening(Box(a, mouth.y0, a + aw, mouth.y1), True, False))
    out.add("alcoves")
    return True


def place_stub(
    canvas: Canvas, rng: np.random.Generator, room: Room, partition_px: int, out: Contents
) -> bool:
    """A partition from one wall into the room with a free end (a wall end), ``partition_px`` thick."""
    b, side = room.box, SIDES[int(rng.integers(4))]
    span = b.w if side in ("W", "E") else b.h  # how far the stub could reach
    length = min(draw_px(rng, *STUB_LENGTH_M), int(0.7 * span), span - px(CLEAR_M))
    along = side_length(b, side)
    lo, hi = px(CLEAR_M), along - px(CLEAR_M) - partition_px
    if length < px(STUB_LENGTH_M[0]) or hi < lo:
        return False
    at = int(rng.integers(lo, hi + 1))
    t = partition_px
    stub = {
        "S": Box(b.x0 + at, b.y0, b.x0 + at + t, b.y0 + length),
        "N": Box(b.x0 + at, b.y1 - length, b.x0 + at + t, b.y1),
        "W": Box(b.x0, b.y0 + at, b.x0 + length, b.y0 + at + t),
        "E": Box(b.x1 - length, b.y0 + at, b.x1, b.y0 + at + t),
    }[side]
    if not room.fits(stub):
        return False
    canvas.fill(stub)
    room.items.append(stub)
    out.add("wall_ends")
    return True


def place_pillar(
    canvas: Canvas, rng: np.random.Generator, room: Room, out: Contents, at: tuple[int, int] | None = None
) -> bool:
    """A round or square pillar, at ``at`` (its centre) or anywhere it fits, ``CLEAR_M`` from all else."""
    round_ = bool(rng.random() < 0.5)
    size = draw_px(rng, *(ROUND_PILLAR_M if round_ else SQUARE_PILLAR_M))
    b, clear = room.box, px(CLEAR_M)
    if at is None:
        if b.w < size + 2 * clear or b.h < size + 2 * clear:
            return False
        x0 = int(rng.integers(b.x0 + clear, b.x1 - clear - size + 1))
        y0 = int(rng.integers(b.y0 + clear, b.y1 - clear - size + 1))
    else:
        x0, y0 = at[0] - size // 2, at[1] - size // 2
    box = Box(x0, y0, x0 + size, y0 + size)
    if not room.fits(box) or 0 in room.box.wall_gaps(box):
        return False
    if round_:
        canvas.disc(box)
    else:
        canvas.fill(box)
    room.items.append(box)
    out.pillars.append((box, round_))
    out.add("round_pillars" if round_ else "square_pillars")
    return True


def place_furniture(canvas: Canvas, rng: np.random.Generator, room: Room, out: Contents) -> bool:
    """A block (desk, cabinet, table): against a wall (in a corner if it comes within ``CLEAR_M`` of one)
    or free-standing."""
    b, clear = room.box, px(CLEAR_M)
    w, h = draw_px(rng, *FURNITURE_LENGTH_M), draw_px(rng, *FURNITURE_DEPTH_M)
    if rng.random() < 0.5:
        w, h = h, w
    if b.w < w or b.h < h:
        return False
    if rng.random() < 0.6:
        side = SIDES[int(rng.integers(4))]
        x0 = int(rng.integers(b.x0, b.x1 - w + 1))
        y0 = int(rng.integers(b.y0, b.y1 - h + 1))
        if side in ("S", "N"):
            y0 = b.y0 if side == "S" else b.y1 - h
            x0 = b.x0 if x0 - b.x0 < clear else (b.x1 - w if b.x1 - x0 - w < clear else x0)
        else:
            x0 = b.x0 if side == "W" else b.x1 - w
            y0 = b.y0 if y0 - b.y0 < clear else (b.y1 - h if b.y1 - y0 - h < clear else y0)
    else:
        if b.w < w + 2 * clear or b.h < h + 2 * clear:
            return False
        x0 = int(rng.integers(b.x0 + clear, b.x1 - clear - w + 1))
        y0 = int(rng.integers(b.y0 + clear, b.y1 - clear - h + 1))
    box = Box(x0, y0, x0 + w, y0 + h)
    if not room.fits(box):
        return False
    canvas.fill(box)
    room.items.append(box)
    out.add("furniture")
    return True


def place_lobby_pillars(canvas: Canvas, rng: np.random.Generator, room: Room, out: Contents) -> None:
    """A grid of pillars over a lobby, spaced evenly, as many as fit ``CLEAR_M`` apart."""
    b = room.box
    nx, ny = int(rng.integers(1, 4)), int(rng.integers(1, 3))
    for i in range(nx):
        for j in range(ny):
            cx = b.x0 + round((i + 1) * b.w / (nx + 1))
            cy = b.y0 + round((j + 1) * b.h / (ny + 1))
            place_pillar(canvas, rng, room, out, (cx, cy))
