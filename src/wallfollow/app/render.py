"""Frames of one robot in its world as RGB arrays, drawn with numpy only (no window, no fonts).

A frame shows the map (obstacles dark), the trail of the robot's centre, its footprint, the laser beams
coloured by the region they belong to, and a strip along the bottom: one box per region coloured by its
range class, one box per action (the chosen one lit) and a bar for the last reward (green right of the
centre for a positive reward, red left of it for a negative one, its length the reward over 10).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.laser import LaserSpec, RangeRegions

RGBArray = NDArray[np.uint8]
FloatArray = NDArray[np.float64]

FREE = (245, 245, 240)
OBSTACLE = (40, 40, 48)
TRAIL = (70, 120, 230)
BODY = (230, 140, 20)
HEADING = (20, 20, 20)
BEAM_OUTSIDE = (170, 170, 170)
# One colour per region (R1 front right ... R4 left), repeated for more regions.
REGION_COLOURS = ((220, 60, 160), (150, 80, 220), (30, 170, 200), (40, 170, 70))
CLASS_COLOURS = ((220, 40, 40), (40, 180, 60), (120, 120, 140))  # LOW, GOOD, HIGH
ACTION_ON, ACTION_OFF = (250, 200, 30), (90, 90, 90)
STRIP_BG = (30, 30, 30)
REWARD_ZERO, REWARD_POS, REWARD_NEG = (200, 200, 200), (60, 200, 80), (220, 50, 50)
# Every colour a frame can hold: frames convert exactly to an 8-bit palette (fast, lossless GIFs).
PALETTE = (
    FREE, OBSTACLE, TRAIL, BODY, HEADING, BEAM_OUTSIDE, *REGION_COLOURS, *CLASS_COLOURS,
    ACTION_ON, ACTION_OFF, STRIP_BG, REWARD_ZERO, REWARD_POS, REWARD_NEG,
)  # fmt: skip
STRIP_PX = 36  # height of the status strip at the bottom [px]


def _clip_box(img: RGBArray, x0: int, y0: int, x1: int, y1: int, colour: tuple[int, int, int]) -> None:
    h, w = img.shape[:2]
    x0, x1 = max(0, min(x0, x1)), min(w, max(x0, x1))
    y0, y1 = max(0, min(y0, y1)), min(h, max(y0, y1))
    if x0 < x1 and y0 < y1:
        img[y0:y1, x0:x1] = colour


def draw_segments(
    img: RGBArray,
    x0: FloatArray,
    y0: FloatArray,
    x1: FloatArray,
    y1: FloatArray,
    colours: NDArray[np.uint8],
    thick: int = 1,
) -> None:
    """Draw segments (x0, y0)-(x1, y1) in pixels, segment k in ``colours[k]``, by dense sampling, clipped."""
    if x0.size == 0:
        return
    h, w = img.shape[:2]
    n = np.maximum(2, np.ceil(np.hypot(x1 - x0, y1 - y0)).astype(np.int64) + 1)
    seg = np.repeat(np.arange(x0.size), n)
    starts = np.cumsum(n) - n
    t = (np.arange(seg.size) - starts[seg]) / (n[seg] - 1)
    px = np.rint(x0[seg] + t * (x1[seg] - x0[seg])).astype(np.int64)
    py = np.rint(y0[seg] + t * (y1[seg] - y0[seg])).astype(np.int64)
    r = thick // 2
    for dx in range(-r, thick - r):
        for dy in range(-r, thick - r):
            qx, qy = px + dx, py + dy
            ok = (qx >= 0) & (qx < w) & (qy >= 0) & (qy < h)
            img[qy[ok], qx[ok]] = colours[seg[ok]]


def draw_polyline(
    img: RGBArray, xs: FloatArray, ys: FloatArray, colour: tuple[int, int, int], thick: int = 1
) -> None:
    """Draw the polyline through pixel points (xs, ys) in one colour, clipped to the image."""
    if xs.size < 2:
        return
    colours = np.tile(np.asarray(colour, dtype=np.uint8), (xs.size - 1, 1))
    draw_segments(img, xs[:-1], ys[:-1], xs[1:], ys[1:], colours, thick)


def fill_polygon(img: RGBArray, xs: FloatArray, ys: FloatArray, colour: tuple[int, int, int]) -> None:
    """Fill a simple polygon with vertices at pixel points (xs, ys): crossing-number test per pixel."""
    h, w = img.shape[:2]
    x0, x1 = max(0, math.floor(xs.min())), min(w - 1, math.ceil(xs.max()))
    y0, y1 = max(0, math.floor(ys.min())), min(h - 1, math.ceil(ys.max()))
    if x0 > x1 or y0 > y1:
        return
    gx, gy = np.meshgrid(np.arange(x0, x1 + 1) + 0.5, np.arange(y0, y1 + 1) + 0.5)
    inside = np.zeros(gx.shape, dtype=np.bool_)
    xj, yj = np.roll(xs, 1), np.roll(ys, 1)
    for xa, ya, xb, yb in zip(xs.tolist(), ys.tolist(), xj.tolist(), yj.tolist(), strict=True):
        if ya == yb:
            continue
        crosses = (ya > gy) != (yb > gy)
        x_at = xa + (gy - ya) * (xb - xa) / (yb - ya)
        inside ^= crosses & (gx < x_at)
    img[y0 : y1 + 1, x0 : x1 + 1][inside] = colour


class FrameRenderer:
    """Draws frames of one world at a fixed scale.

    Args:
        grid: the map.
        footprint_m: robot footprint polygon (k, 2) in the robot frame [m].
        laser: the laser, for beam bearings and its mount.
        regions: the encoder's laser regions (beam colours).
        width_px: frame width; the height follows the map's aspect ratio plus the status strip.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        footprint_m: FloatArray,
        laser: LaserSpec,
        regions: RangeRegions,
        width_px: int = 800,
    ) -> None:
        self.grid = grid
        self.footprint_m = np.asarray(footprint_m, dtype=np.float64)
        self.laser = laser
        self.bearings_rad = np.radians(laser.bearings_deg)
        self.region_of_beam = regions.region_of_beam(laser.bearings_deg)
        self.n_regions = regions.n_regions
        ny, nx = grid.shape
        self.width_px = int(width_px)
        self.px_per_m = self.width_px / (nx * grid.resolution_m)
        self.map_h = max(1, round(ny * grid.resolution_m * self.px_per_m))
        self.height_px = self.map_h + STRIP_PX
        # Nearest-neighbour scaling of the grid; image row 0 is the highest y.
        cols = np.minimum((np.arange(self.width_px) + 0.5) / self.width_px * nx, nx - 1).astype(np.int64)
        rows = np.minimum((np.arange(self.map_h) + 0.5) / self.map_h * ny, ny - 1).astype(np.int64)
        occ = grid.occupied[::-1][rows][:, cols]
        base = np.empty((self.height_px, self.width_px, 3), dtype=np.uint8)
        base[: self.map_h] = FREE
        base[: self.map_h][occ] = OBSTACLE
        base[self.map_h :] = STRIP_BG
        self._base = base
        palette = np.array([BEAM_OUTSIDE, *REGION_COLOURS], dtype=np.uint8)
        rob = self.region_of_beam
        self._beam_colours = palette[np.where(rob < 0, 0, 1 + rob % len(REGION_COLOURS))]

    @property
    def shape(self) -> tuple[int, int, int]:
        """(height, width, 3) of every frame."""
        return (self.height_px, self.width_px, 3)

    def to_px(self, x_m: FloatArray, y_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Pixel coordinates (column, row) of world points [m]."""
        x0, _, _, y1 = self.grid.bounds_m
        return (np.asarray(x_m) - x0) * self.px_per_m, (y1 - np.asarray(y_m)) * self.px_per_m

    def draw(
        self,
        pose: FloatArray,
        trail: Sequence[tuple[float, float]] = (),
        ranges_m: FloatArray | None = None,
        classes: Sequence[int] = (),
        action: int | None = None,
        reward: float | None = None,
        beams: bool = True,
    ) -> RGBArray:
        """One frame (height, width, 3) uint8.

        Args:
            pose: (x [m], y [m], theta [rad]).
            trail: past centre positions [m], oldest first.
            ranges_m: a full scan (beams,) [m]; None draws no beams.
            classes: each region's range class (0 LOW, 1 GOOD, 2 HIGH).
            action: the last action (0 forward, 1 left, 2 right), or None.
            reward: the last reward, or None.
            beams: draw the beams.
        """
        img = self._base.copy()
        x, y, th = (float(v) for v in pose[:3])
        c, s = math.cos(th), math.sin(th)
        if beams and ranges_m is not None:
            mx, my = self.laser.mount_x_m, self.laser.mount_y_m
            lx, ly = x + c * mx - s * my, y + s * mx + c * my
            ang = th + self.bearings_rad
            ex, ey = lx + ranges_m * np.cos(ang), ly + ranges_m * np.sin(ang)
            (lpx, lpy), (epx, epy) = self.to_px(np.array([lx]), np.array([ly])), self.to_px(ex, ey)
            every = slice(None, None, 2)  # every other beam keeps the fan readable
            k = epx[every].size
            draw_segments(
                img, np.full(k, lpx[0]), np.full(k, lpy[0]), epx[every], epy[every], self._beam_colours[every]
            )
        if len(trail) >= 2:
            t = np.asarray(trail, dtype=np.float64)
            tx, ty = self.to_px(t[:, 0], t[:, 1])
            draw_polyline(img, tx, ty, TRAIL, thick=2)
        fp = self.footprint_m
        fx, fy = self.to_px(x + c * fp[:, 0] - s * fp[:, 1], y + s * fp[:, 0] + c * fp[:, 1])
        fill_polygon(img, fx, fy, BODY)
        hx, hy = self.to_px(np.array([x, x + 0.3 * c]), np.array([y, y + 0.3 * s]))
        draw_polyline(img, hx, hy, HEADING, thick=2)
        self._strip(img, classes, action, reward)
        return img

    def _strip(self, img: RGBArray, classes: Sequence[int], action: int | None, reward: float | None) -> None:
        top, bottom = self.map_h + 6, self.height_px - 6
        for i, cls in enumerate(classes):  # region boxes, R1 leftmost, framed in the region's colour
            x0 = 6 + i * 34
            _clip_box(img, x0, top, x0 + 30, bottom, REGION_COLOURS[i % len(REGION_COLOURS)])
            _clip_box(img, x0 + 3, top + 3, x0 + 27, bottom - 3, CLASS_COLOURS[int(cls)])
        ax = 6 + max(len(classes), self.n_regions) * 34 + 14
        for a in range(3):  # forward, left, right
            _clip_box(
                img, ax + a * 26, top, ax + a * 26 + 22, bottom, ACTION_ON if a == action else ACTION_OFF
            )
        mid = ax + 3 * 26 + 14 + (self.width_px - ax - 3 * 26 - 20) // 2
        half = (self.width_px - ax - 3 * 26 - 20) // 2
        _clip_box(img, mid - 1, top, mid + 1, bottom, REWARD_ZERO)
        if reward:
            length = round(min(1.0, abs(reward) / 10.0) * half)
            length = max(length, 3)
            if reward > 0:
                _clip_box(img, mid + 1, top + 6, mid + 1 + length, bottom - 6, REWARD_POS)
            else:
                _clip_box(img, mid - 1 - length, top + 6, mid - 1, bottom - 6, REWARD_NEG)


def _codes(rgb: NDArray[np.uint8]) -> NDArray[np.int64]:
    """One integer per pixel, 0xRRGGBB; sorting codes sorts colours as ``np.unique(axis=0)`` does."""
    c = rgb.astype(np.int64)
    out: NDArray[np.int64] = (c[..., 0] << 16) | (c[..., 1] << 8) | c[..., 2]
    return out


_PALETTE_RGB = np.unique(np.asarray(PALETTE, dtype=np.uint8), axis=0)
_PALETTE_CODES = _codes(_PALETTE_RGB)


def palette_rgb() -> NDArray[np.uint8]:
    """(colours, 3) of ``PALETTE``, in the order ``to_palette`` indexes them."""
    return _PALETTE_RGB.copy()


def to_palette(frame: RGBArray) -> NDArray[np.uint8] | None:
    """Palette indices (H, W) of a frame drawn by ``FrameRenderer``, or None if it holds other colours."""
    codes = _codes(frame)
    idx = np.minimum(np.searchsorted(_PALETTE_CODES, codes), _PALETTE_CODES.size - 1)
    if not np.array_equal(_PALETTE_CODES[idx], codes):
        return None
    return idx.astype(np.uint8)
