"""Procedural floor plans: rooms on corridors, for measuring a wall follower on buildings it has never seen.

A building is a stack of horizontal strips, bands of rooms and corridors between them, inside 0.2 m outer
walls: one corridor with rooms on both sides, a corridor along one outer wall with rooms on the other, or
two corridors with a middle band (one or two rows of rooms) between them. Branch corridors cross bands
(joining two corridors, or ending at an outer wall). Each band is cut into rooms by thin partitions
(0.04-0.12 m); each room has a 0.8-1.6 m door to a corridor and maybe a second one or a door to its
neighbour. Rooms hold alcoves opening onto the corridor, partitions with a free end (wall ends), round and
square pillars and furniture blocks; a room may be a lobby open to the corridor with a grid of pillars,
and a corner room may be left out of the building (an L-shaped outline). Columns may stand out of the
corridor walls. Every gap between two obstacles is either closed (they touch) or at least
``rooms.CLEAR_M`` wide, doors aside, so the free space is one piece a Pioneer can reach everywhere.
Finally the plan is flipped and turned by one of the square's 8 symmetries.

Everything is drawn from one ``numpy.random.Generator``: the same seed gives the same plan, bit for bit.
The outer walls touch the bitmap's edges, so Stage (scaling the obstacle pixels' bounding box to the
floorplan's ``size``) places the pixels exactly on the simulator's grid.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.rooms import (
    CLEAR_M,
    PIXEL_M,
    Box,
    Canvas,
    Contents,
    Opening,
    Room,
    cut_door,
    draw_px,
    place_alcove,
    place_furniture,
    place_lobby_pillars,
    place_pillar,
    place_stub,
    px,
)
from wallfollow.sim.starts import StartSampler

OUTER_WALL_M = 0.2
MAIN_WALL_M = (0.1, 0.2)  # walls between rooms and corridors [m]
PARTITION_M = (0.04, 0.12)  # thin partitions between rooms [m]
CORRIDOR_M = (1.6, 2.6)  # clear width of a main corridor [m]
BRANCH_M = (1.4, 2.2)  # clear width of a branch corridor [m]
ROOM_DEPTH_M = (3.0, 6.0)  # depth of a band of rooms along an outer wall [m]
MIDDLE_DEPTH_M = (3.0, 8.0)  # depth of a band between two corridors [m]
TWO_ROWS_MIN_M = 6.4  # a middle band this deep may hold two rows of rooms back to back [m]
ROOM_WIDTH_M = (2.6, 6.5)  # width of a room along its band [m]
BUILDING_LENGTH_M = (14.0, 28.0)  # clear length of the building along its corridors [m]
LOBBY_MIN_M = (4.0, 3.6)  # smallest room (width, depth) that may be a lobby [m]
COLUMN_M = ((0.3, 0.5), (0.1, 0.3))  # (width, how far it stands out) of a column on a corridor wall [m]
MIN_CORRIDOR_LEFT_M = 1.4  # a corridor stays at least this wide beside columns [m]
START_DISTANCE_M = 0.75  # the world file's robot starts this far from a wall on its left [m]
TEST_SEED_MIN = 1_000_000  # seeds from here up make the fixed test set (experiments/testset.py): no training

TEMPLATES = (("band", "corridor", "band"), ("band", "corridor", "middle", "corridor", "band"),
             ("corridor", "band"), ("band", "corridor"))  # fmt: skip
TEMPLATE_WEIGHTS = (0.45, 0.3, 0.125, 0.125)

_Transform = Callable[[float, float], tuple[float, float, bool]]


@dataclass(frozen=True)
class Door:
    """A door's clear opening, ``width_m`` wide and centred on (``x_m``, ``y_m``) inside its wall, in
    world coordinates (the map about the origin, as the world file places it). ``along_x``: the
    opening spans x (a gap in a horizontal wall). Same fields as the built-in worlds' ``doors.json``."""

    x_m: float
    y_m: float
    width_m: float
    along_x: bool


@dataclass(frozen=True)
class Pillar:
    """A free-standing pillar: centre (world coordinates [m]), diameter or side [m], round or square."""

    x_m: float
    y_m: float
    size_m: float
    round: bool


@dataclass(frozen=True, eq=False)
class Floorplan:
    """A generated building.

    Attributes:
        solid: obstacle pixels (ny, nx), row 0 the lowest y; one pixel is one ``PIXEL_M`` grid cell.
        doors: every door cut (not alcove mouths or lobby openings).
        pillars: every free-standing pillar.
        counts: how many of each feature were placed (rooms, doors, alcoves, wall_ends, furniture, ...).
        robot_pose: a start pose (x [m], y [m], yaw [deg]) in world coordinates, 0.75 m from a wall on the
            robot's left: the world file's robot.
        starts: the sampler ``robot_pose`` was drawn from, on ``grid()``: a map of the plan takes its
            distance field and start poses instead of finding them again (None: ``grid()`` is made anew).
    """

    solid: NDArray[np.bool_]
    doors: tuple[Door, ...]
    pillars: tuple[Pillar, ...]
    counts: Mapping[str, int]
    robot_pose: tuple[float, float, float]
    starts: StartSampler | None = field(default=None, repr=False)

    @property
    def size_m(self) -> tuple[float, float]:
        """Extent (x, y) [m]."""
        ny, nx = self.solid.shape
        return (nx * PIXEL_M, ny * PIXEL_M)

    @property
    def origin_m(self) -> tuple[float, float]:
        """World coordinates [m] of the bitmap's lower-left corner: the origin's cell edge nearest to half
        the size, so the pixels lie on Stage's cell lattice (anchored at the world origin) whatever their
        count, and the world file places them cell for cell."""
        ny, nx = self.solid.shape
        return (-(nx // 2) * PIXEL_M, -(ny // 2) * PIXEL_M)

    @property
    def centre_m(self) -> tuple[float, float]:
        """World coordinates [m] of the bitmap's centre: the world file's floorplan pose."""
        (x0, y0), (w_m, h_m) = self.origin_m, self.size_m
        return (x0 + w_m / 2.0, y0 + h_m / 2.0)

    def grid(self) -> OccupancyGrid:
        """The plan as the simulator's grid, where the world file places it (on its own copy of the pixels;
        the same grid at every call once the plan has ``starts``, so its distance field is found once)."""
        if self.starts is not None:
            return self.starts.grid
        return OccupancyGrid(self.solid.copy(), PIXEL_M, self.origin_m)


def generate(rng: np.random.Generator) -> Floorplan:
    """A random building drawn from ``rng`` (see the module's docstring for what it holds)."""
    b = _Building(rng)
    b.lay_out()
    return b.finish()


@dataclass
class _Row:
    """A row of rooms in a band: its clear box and the sides with a corridor behind the wall."""

    box: Box
    exits: dict[str, int]  # side -> wall thickness [pixels]
    corridor_px: dict[str, int]  # side -> clear width of the corridor there [pixels]


class _Building:
    """The plan while it is drawn: strips, rooms and what they hold."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.kinds = TEMPLATES[int(rng.choice(len(TEMPLATES), p=TEMPLATE_WEIGHTS))]
        self.t_out = px(OUTER_WALL_M)
        length = draw_px(rng, *BUILDING_LENGTH_M)
        depth = {"corridor": CORRIDOR_M, "middle": MIDDLE_DEPTH_M, "band": ROOM_DEPTH_M}
        self.heights = [draw_px(rng, *depth[k]) for k in self.kinds]
        self.walls = [draw_px(rng, *MAIN_WALL_M) for _ in self.kinds[1:]]
        self.width = length + 2 * self.t_out
        self.height = 2 * self.t_out + sum(self.heights) + sum(self.walls)
        self.canvas = Canvas(self.width, self.height)
        self.contents = Contents()
        self.rooms: list[Room] = []
        self.rows: list[tuple[_Row, list[Room | None]]] = []  # rooms in order along x; None: left out
        self.voids_left = 1
        self.lobbies_left = 1

    def lay_out(self) -> None:
        """Corridors, then bands of rooms with their doors, then what the rooms hold."""
        y = self.t_out
        strips = []
        for i, kind in enumerate(self.kinds):
            box = Box(self.t_out, y, self.width - self.t_out, y + self.heights[i])
            strips.append((kind, box))
            y = box.y1 + (self.walls[i] if i < len(self.walls) else 0)
        for kind, box in strips:
            if kind == "corridor":
                self.canvas.carve(box)
        for i, (kind, box) in enumerate(strips):
            if kind == "corridor":
                continue
            below = (self.walls[i - 1], strips[i - 1][1].h) if i > 0 else None
            above = (self.walls[i], strips[i + 1][1].h) if i + 1 < len(strips) else None
            self._band(box, below, above, outer=i in (0, len(strips) - 1))
        for row, rooms in self.rows:
            self._doors(row, rooms)
        for room in self.rooms:
            self._furnish(room)
        if self.rng.random() < 0.4:
            for row, rooms in self.rows:
                self._columns(row, rooms)

    def _band(
        self, box: Box, below: tuple[int, int] | None, above: tuple[int, int] | None, outer: bool
    ) -> None:
        """Branch corridors across the band, then its rooms in one or two rows per segment."""
        rng = self.rng
        both = below is not None and above is not None
        n = (1 + int(rng.random() < 0.4)) if both else int(rng.random() < 0.3)
        segments = []
        x, west = box.x0, 0
        for bx0, bx1, wall in self._branches(box, n):
            self.canvas.carve(
                Box(bx0, box.y0 - (below[0] if below else 0), bx1, box.y1 + (above[0] if above else 0))
            )
            if bx0 > x:
                segments.append((x, bx0 - wall, west, wall))
            x, west = bx1 + wall, wall
        if x < box.x1:
            segments.append((x, box.x1, west, 0))
        for sx0, sx1, west_wall, east_wall in segments:
            seg = Box(sx0, box.y0, sx1, box.y1)
            for row in self._rows(seg, below, above):
                if west_wall:
                    row.exits["W"], row.corridor_px["W"] = west_wall, 0
                if east_wall:
                    row.exits["E"], row.corridor_px["E"] = east_wall, 0
                self._rooms(row, outer)

    def _branches(self, box: Box, n: int) -> list[tuple[int, int, int]]:
        """Up to ``n`` branch corridors (x0, x1, wall) across ``box``: flush with an end of the band or
        leaving room for at least one room on each side."""
        rng, min_room = self.rng, px(ROOM_WIDTH_M[0])
        for _ in range(20):
            spans = []
            for _ in range(n):
                w, wall = draw_px(rng, *BRANCH_M), draw_px(rng, *MAIN_WALL_M)
                x0 = int(rng.integers(box.x0, box.x1 - w + 1))
                x0 = box.x0 if x0 - box.x0 < min_room + wall else x0
                x0 = box.x1 - w if box.x1 - x0 - w < min_room + wall else x0
                spans.append((x0, x0 + w, wall))
            spans.sort()
            if all(b[0] - a[1] >= min_room + a[2] + b[2] for a, b in itertools.pairwise(spans)):
                return spans
        if n == 0:
            return []
        w, wall = draw_px(rng, *BRANCH_M), draw_px(rng, *MAIN_WALL_M)
        return [(box.x0, box.x0 + w, wall)]  # flush with the band's west end: the band is crossed

    def _rows(self, seg: Box, below: tuple[int, int] | None, above: tuple[int, int] | None) -> list[_Row]:
        """One row facing the corridor(s) of the band, or two back to back in a deep middle band."""
        exits: dict[str, int] = {}
        widths: dict[str, int] = {}
        if below is not None:
            exits["S"], widths["S"] = below
        if above is not None:
            exits["N"], widths["N"] = above
        if len(exits) == 2 and seg.h >= px(TWO_ROWS_MIN_M) and self.rng.random() < 0.6:
            wall = draw_px(self.rng, *PARTITION_M)
            cut = seg.y0 + int(self.rng.integers(px(ROOM_DEPTH_M[0]), seg.h - wall - px(ROOM_DEPTH_M[0]) + 1))
            return [
                _Row(Box(seg.x0, seg.y0, seg.x1, cut), {"S": exits["S"]}, {"S": widths["S"]}),
                _Row(Box(seg.x0, cut + wall, seg.x1, seg.y1), {"N": exits["N"]}, {"N": widths["N"]}),
            ]
        return [_Row(seg, exits, widths)]

    def _rooms(self, row: _Row, outer: bool) -> None:
        """Cut a row into rooms by thin partitions; each is a room, a lobby or left out of the building."""
        rng, b = self.rng, row.box
        lo, hi = px(ROOM_WIDTH_M[0]), px(ROOM_WIDTH_M[1])
        wall = draw_px(rng, *PARTITION_M)
        widths, left = [], b.w
        while left > hi:
            w = int(rng.integers(lo, min(hi, left - wall - lo) + 1))
            widths.append(w)
            left -= w + wall
        widths.append(left)
        rooms: list[Room | None] = []
        x = b.x0
        for k, w in enumerate(widths):
            box = Box(x, b.y0, x + w, b.y1)
            exits = {s: t for s, t in row.exits.items() if s in ("S", "N")}
            if k == 0 and "W" in row.exits:
                exits["W"] = row.exits["W"]
            if k == len(widths) - 1 and "E" in row.exits:
                exits["E"] = row.exits["E"]
            rooms.append(self._room(box, exits, outer, first_or_last=k in (0, len(widths) - 1)))
            x += w + wall
        self.rows.append((row, rooms))

    def _room(self, box: Box, exits: dict[str, int], outer: bool, first_or_last: bool) -> Room | None:
        rng = self.rng
        at_end = box.x0 == self.t_out or box.x1 == self.width - self.t_out
        if outer and first_or_last and at_end and set(exits) <= {"S", "N"} and self.voids_left:
            if rng.random() < 0.15:
                self.voids_left -= 1
                self.contents.add("left_out")
                return None
        room = Room(box, dict(exits))
        self.canvas.carve(box)
        self.rooms.append(room)
        front = [s for s in exits if s in ("S", "N")]
        big = box.w >= px(LOBBY_MIN_M[0]) and box.h >= px(LOBBY_MIN_M[1])
        if big and front and self.lobbies_left and rng.random() < 0.2:
            self.lobbies_left -= 1
            side = front[int(rng.integers(len(front)))]
            a, c = draw_px(rng, 0.0, 1.0), draw_px(rng, 0.0, 1.0)
            wall = exits[side]
            y0, y1 = (box.y0 - wall, box.y0) if side == "S" else (box.y1, box.y1 + wall)
            opening = Box(box.x0 + a, y0, box.x1 - c, y1)
            self.canvas.carve(opening)
            room.openings.append(Opening(opening, True, False))
            room.exits, room.lobby = {}, True  # no doors: it is open to the corridor
            self.contents.add("lobbies")
            place_lobby_pillars(self.canvas, rng, room, self.contents)
        return room

    def _doors(self, row: _Row, rooms: list[Room | None]) -> None:
        """A door to a corridor for every room, an alcove off the corridor (p 0.4), then maybe a second
        door to a corridor (p 0.25) and doors between neighbours (p 0.3)."""
        rng = self.rng
        for room in rooms:
            if room is None:
                continue
            self.contents.add("rooms")
            sides = [s for i in rng.permutation(len(room.exits)) for s in [list(room.exits)[i]]]
            if sides and cut_door(self.canvas, rng, room, sides[0], room.exits[sides[0]]) is not None:
                self.contents.add("doors")
            front = [s for s in sides if s in ("S", "N")]
            if front and rng.random() < 0.4:
                side, partition = front[-1], draw_px(rng, *PARTITION_M)
                any(place_alcove(self.canvas, rng, room, side, partition, self.contents) for _ in range(3))
            if len(sides) > 1 and rng.random() < 0.25:
                if cut_door(self.canvas, rng, room, sides[1], room.exits[sides[1]]) is not None:
                    self.contents.add("doors")
        for west, east in itertools.pairwise(rooms):
            if west is not None and east is not None and rng.random() < 0.3:
                if cut_door(self.canvas, rng, west, "E", east.box.x0 - west.box.x1, east) is not None:
                    self.contents.add("doors")

    def _furnish(self, room: Room) -> None:
        """A wall end (p 0.35), a pillar (p 0.25) and up to three pieces of furniture, where they fit."""
        rng, canvas, out = self.rng, self.canvas, self.contents
        if room.lobby:
            return  # its pillars are placed
        partition = draw_px(rng, *PARTITION_M)
        if rng.random() < 0.35:
            any(place_stub(canvas, rng, room, partition, out) for _ in range(5))
        if rng.random() < 0.25:
            any(place_pillar(canvas, rng, room, out) for _ in range(5))
        for _ in range(int(rng.integers(0, 4))):
            any(place_furniture(canvas, rng, room, out) for _ in range(5))

    def _columns(self, row: _Row, rooms: list[Room | None]) -> None:
        """Columns standing out of a corridor wall where a partition meets it, clear of its openings."""
        rng = self.rng
        for side in [s for s in row.exits if s in ("S", "N")]:
            room_max = (row.corridor_px[side] - px(MIN_CORRIDOR_LEFT_M)) // 2
            for west, east in itertools.pairwise(rooms):
                if west is None or east is None or rng.random() < 0.5:
                    continue
                w = draw_px(rng, *COLUMN_M[0])
                out_px = min(draw_px(rng, *COLUMN_M[1]), room_max)
                if out_px < px(COLUMN_M[1][0]):
                    continue
                cx, wall = (west.box.x1 + east.box.x0) // 2, row.exits[side]
                y = row.box.y0 - wall if side == "S" else row.box.y1 + wall
                col = (
                    Box(cx - w // 2, y - out_px, cx - w // 2 + w, y)
                    if side == "S"
                    else Box(cx - w // 2, y, cx - w // 2 + w, y + out_px)
                )
                gaps = [o.box for r in (west, east) for o in r.openings]
                if all(col.distance(g) >= px(CLEAR_M) / 2 for g in gaps):
                    self.canvas.fill(col)
                    self.contents.add("columns")

    def finish(self) -> Floorplan:
        """Turn the drawing by a random symmetry of the square and record doors, pillars and a start."""
        k = int(self.rng.integers(8))
        solid, transform = _symmetry(self.canvas.solid, k)
        ny, nx = solid.shape
        half_x, half_y = (nx // 2) * PIXEL_M, (ny // 2) * PIXEL_M  # as Floorplan.origin_m
        doors = {o.box: o.along_x for room in self.rooms for o in room.openings if o.door}  # a door between
        door_recs = []  # two rooms is in both, once here
        for box, along_x in doors.items():
            cx, cy, swapped = transform((box.x0 + box.x1) / 2.0, (box.y0 + box.y1) / 2.0)
            width = (box.w if along_x else box.h) * PIXEL_M
            door_recs.append(Door(cx * PIXEL_M - half_x, cy * PIXEL_M - half_y, width, along_x != swapped))
        pillars = []
        for box, round_ in self.contents.pillars:
            cx, cy, _ = transform((box.x0 + box.x1) / 2.0, (box.y0 + box.y1) / 2.0)
            pillars.append(Pillar(cx * PIXEL_M - half_x, cy * PIXEL_M - half_y, box.w * PIXEL_M, round_))
        grid = OccupancyGrid(solid.copy(), PIXEL_M, (-half_x, -half_y))
        starts = StartSampler(grid, START_DISTANCE_M, where="generated floor plan")
        cand = starts.candidates
        x, y, theta = cand[int(self.rng.integers(cand.shape[0]))].tolist()
        pose = (round(x, 3), round(y, 3), round(float(np.degrees(theta)), 1))
        counts = dict(sorted(self.contents.counts.items()))
        return Floorplan(solid, tuple(door_recs), tuple(pillars), counts, pose, starts)


def _symmetry(solid: NDArray[np.bool_], k: int) -> tuple[NDArray[np.bool_], _Transform]:
    """The ``k``-th (0-7) symmetry of the square applied to the pixels (flip x, flip y, transpose), and the
    same map for points in pixel coordinates (returning whether x and y were swapped)."""
    ny, nx = solid.shape
    flip_x, flip_y, swap = bool(k & 1), bool(k & 2), bool(k & 4)
    out = solid[:, ::-1] if flip_x else solid
    out = out[::-1, :] if flip_y else out
    out = out.T if swap else out

    def transform(x: float, y: float) -> tuple[float, float, bool]:
        x = nx - x if flip_x else x
        y = ny - y if flip_y else y
        return (y, x, True) if swap else (x, y, False)

    return np.ascontiguousarray(out), transform
