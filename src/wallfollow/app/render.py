"""Frames of one robot in its world as RGB arrays: the map drawn with numpy, the text with Pillow's
built-in font, unsmoothed, so that every pixel keeps one of the palette's colours (exact, fast GIFs).

A frame shows the map (obstacles dark), the trail of the robot's centre, its footprint, the laser beams
coloured by the region they belong to, and each region as a wedge (its bounds, the GOOD band's two arcs)
labelled with its class (L, G, H). Below the map a panel: each region's class, the state, the action
(the chosen one lit), the reward (a bar: green right of the centre line for a positive reward, red left of
it for a negative one, its length the reward over 10), the current state's Q row (the greedy value lit)
and a legend of the colours. Frame heights are a multiple of 16 px, so an MP4 encoder need not resize.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont

from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.laser import LaserSpec, RangeRegions
from wallfollow.task.reward import action_name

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
TEXT = (235, 235, 235)
WEDGE = (110, 110, 110)  # region bounds and the GOOD band's arcs on the map
# Every colour a frame can hold: frames convert exactly to an 8-bit palette (fast, lossless GIFs).
PALETTE = (
    FREE, OBSTACLE, TRAIL, BODY, HEADING, BEAM_OUTSIDE, *REGION_COLOURS, *CLASS_COLOURS,
    ACTION_ON, ACTION_OFF, STRIP_BG, REWARD_ZERO, REWARD_POS, REWARD_NEG, TEXT, WEDGE,
)  # fmt: skip
CLASS_LETTERS = ("L", "G", "H")  # LOW, GOOD, HIGH
PANEL_PX = 100  # least height of the panel below the map [px]; more to make the frame a multiple of 16
FRAME_BLOCK_PX = 16  # frame heights are a multiple of this: video encoders' macro block
FONT_PX = 12
ROW_PX = (6, 40, 62, 81)  # tops of the panel's rows: classes & action & reward, Q row, legend, legend


def _clip_box(img: RGBArray, x0: int, y0: int, x1: int, y1: int, colour: tuple[int, int, int]) -> None:
    h, w = img.shape[:2]
    x0, x1 = max(0, min(x0, x1)), min(w, max(x0, x1))
    y0, y1 = max(0, min(y0, y1)), min(h, max(y0, y1))
    if x0 < x1 and y0 < y1:
        img[y0:y1, x0:x1] = colour


@functools.cache
def _font() -> Any:
    """Pillow's built-in font (no font file needed)."""
    return ImageFont.load_default(size=FONT_PX)


Text = tuple[float, float, str, tuple[int, int, int]]  # (x [px], top y [px], text, colour)


def draw_texts(img: RGBArray, texts: Sequence[Text]) -> None:
    """Write each text at its pixel position, unsmoothed (one colour per glyph), clipped to the image."""
    if not texts:
        return
    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im)
    draw.fontmode = "1"  # no anti-aliasing: the frame keeps the palette's colours
    for x, y, text, colour in texts:
        draw.text((x, y), text, fill=colour, font=_font())
    img[:] = np.asarray(im)


def text_px(text: str) -> int:
    """Width [px] of ``text`` in the frame's font."""
    width: float = _font().getlength(text)
    return math.ceil(width)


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
        regions: the encoder's laser regions (beam colours, the wedges and their labels).
        width_px: frame width; the height follows the map's aspect ratio plus the panel.
        reward_region: the region (0-based) whose class the reward reads, named in the legend.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        footprint_m: FloatArray,
        laser: LaserSpec,
        regions: RangeRegions,
        width_px: int = 800,
        reward_region: int | None = None,
        n_actions: int = 3,
    ) -> None:
        self.grid = grid
        self.n_actions = n_actions  # boxes of the "last step" row
        self.footprint_m = np.asarray(footprint_m, dtype=np.float64)
        self.laser = laser
        self.regions = regions
        self.reward_region = reward_region
        self.bearings_rad = np.radians(laser.bearings_deg)
        self.region_of_beam = regions.region_of_beam(laser.bearings_deg)
        self.n_regions = regions.n_regions
        ny, nx = grid.shape
        self.width_px = int(width_px)
        self.px_per_m = self.width_px / (nx * grid.resolution_m)
        self.map_h = max(1, round(ny * grid.resolution_m * self.px_per_m))
        self.height_px = -(-(self.map_h + PANEL_PX) // FRAME_BLOCK_PX) * FRAME_BLOCK_PX
        self.panel_px = self.height_px - self.map_h
        # Nearest-neighbour scaling of the grid; image row 0 is the highest y.
        cols = np.minimum((np.arange(self.width_px) + 0.5) / self.width_px * nx, nx - 1).astype(np.int64)
        rows = np.minimum((np.arange(self.map_h) + 0.5) / self.map_h * ny, ny - 1).astype(np.int64)
        occ = grid.occupied[::-1][rows][:, cols]
        base = np.empty((self.height_px, self.width_px, 3), dtype=np.uint8)
        base[: self.map_h] = FREE
        base[: self.map_h][occ] = OBSTACLE
        base[self.map_h :] = STRIP_BG
        self._base = base
        self._draw_legend(base)  # the same in every frame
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
        state: int | None = None,
        q_row: FloatArray | None = None,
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
            state: the state index, written in the panel.
            q_row: the state's Q values (3,), written in the panel, the greedy one lit.
        """
        img = self._base.copy()
        x, y, th = (float(v) for v in pose[:3])
        c, s = math.cos(th), math.sin(th)
        mx, my = self.laser.mount_x_m, self.laser.mount_y_m
        lx, ly = x + c * mx - s * my, y + s * mx + c * my  # the laser, where the beams start
        if beams and ranges_m is not None:
            ang = th + self.bearings_rad
            ex, ey = lx + ranges_m * np.cos(ang), ly + ranges_m * np.sin(ang)
            (lpx, lpy), (epx, epy) = self.to_px(np.array([lx]), np.array([ly])), self.to_px(ex, ey)
            every = slice(None, None, 2)  # every other beam keeps the fan readable
            k = epx[every].size
            draw_segments(
                img, np.full(k, lpx[0]), np.full(k, lpy[0]), epx[every], epy[every], self._beam_colours[every]
            )
        texts = self._wedges(img, lx, ly, th, classes)
        if len(trail) >= 2:
            t = np.asarray(trail, dtype=np.float64)
            tx, ty = self.to_px(t[:, 0], t[:, 1])
            draw_polyline(img, tx, ty, TRAIL, thick=2)
        fp = self.footprint_m
        fx, fy = self.to_px(x + c * fp[:, 0] - s * fp[:, 1], y + s * fp[:, 0] + c * fp[:, 1])
        fill_polygon(img, fx, fy, BODY)
        hx, hy = self.to_px(np.array([x, x + 0.3 * c]), np.array([y, y + 0.3 * s]))
        draw_polyline(img, hx, hy, HEADING, thick=2)
        texts += self._panel(img, classes, action, reward, state, q_row)
        draw_texts(img, texts)
        return img

    def _wedges(self, img: RGBArray, lx: float, ly: float, th: float, classes: Sequence[int]) -> list[Text]:
        """Each region's bounds and the GOOD band's arcs around the laser at (lx, ly) [m], and a box
        labelled with the region's class outside the band; returns the labels' texts."""
        bounds = np.radians(np.asarray(self.regions.bounds_deg)) + th
        low, high = self.regions.low_m, self.regions.high_m
        (ox,), (oy,) = self.to_px(np.array([lx]), np.array([ly]))
        ex, ey = self.to_px(lx + high * np.cos(bounds), ly + high * np.sin(bounds))
        draw_segments(img, np.full(bounds.size, ox), np.full(bounds.size, oy), ex, ey,
                      np.tile(np.asarray(WEDGE, dtype=np.uint8), (bounds.size, 1)))  # fmt: skip
        arc = np.linspace(bounds[0], bounds[-1], 48)
        for r_m in (low, high):
            ax, ay = self.to_px(lx + r_m * np.cos(arc), ly + r_m * np.sin(arc))
            draw_polyline(img, ax, ay, WEDGE)
        texts: list[Text] = []
        r_px = max(high * self.px_per_m + 16.0, 44.0)
        for i, cls in enumerate(classes):
            mid = 0.5 * (bounds[i] + bounds[i + 1])
            label = f"R{i + 1} {CLASS_LETTERS[int(cls)]}"
            w = text_px(label) + 6
            cx = min(max(ox + r_px * math.cos(mid), w / 2 + 2), self.width_px - w / 2 - 2)
            cy = min(max(oy - r_px * math.sin(mid), 10), self.map_h - 10)  # inside the map
            x0, y0 = round(cx - w / 2), round(cy - 8)
            _clip_box(img, x0 - 2, y0 - 2, x0 + w + 2, y0 + 17, REGION_COLOURS[i % len(REGION_COLOURS)])
            _clip_box(img, x0, y0, x0 + w, y0 + 15, CLASS_COLOURS[int(cls)])
            texts.append((x0 + 3, y0, label, TEXT))
        return texts

    def _panel(
        self,
        img: RGBArray,
        classes: Sequence[int],
        action: int | None,
        reward: float | None,
        state: int | None,
        q_row: FloatArray | None,
    ) -> list[Text]:
        """The panel's first two rows: region classes, state, action, reward bar; the Q row."""
        top = self.map_h + ROW_PX[0]
        texts: list[Text] = []
        x = 6
        for i, cls in enumerate(classes):  # one box per region: its colour framing its class's
            _clip_box(img, x, top, x + 50, top + 26, REGION_COLOURS[i % len(REGION_COLOURS)])
            _clip_box(img, x + 3, top + 3, x + 47, top + 23, CLASS_COLOURS[int(cls)])
            texts.append((x + 8, top + 6, f"R{i + 1} {CLASS_LETTERS[int(cls)]}", TEXT))
            x += 54
        x += 6
        texts.append((x, top + 6, f"state {state}" if state is not None else "state -", TEXT))
        x += text_px("state 000") + 14
        texts.append((x, top + 6, "last step:", TEXT))
        x += text_px("last step:") + 6
        for a in range(self.n_actions):  # the action that led here, lit
            on, label = a == action, action_name(a)
            _clip_box(img, x, top, x + 54, top + 26, ACTION_ON if on else ACTION_OFF)
            texts.append((x + (54 - text_px(label)) / 2, top + 6, label, HEADING if on else TEXT))
            x += 58
        x += 8
        texts.append((x, top + 6, f"reward {reward:+.2f}" if reward is not None else "reward -", TEXT))
        x += text_px("reward +00.00") + 6
        self._reward_bar(img, x, self.width_px - 6, top, top + 26, reward)
        texts += self._q_row(self.map_h + ROW_PX[1], state, q_row)
        return texts

    @staticmethod
    def _reward_bar(img: RGBArray, x0: int, x1: int, top: int, bottom: int, reward: float | None) -> None:
        """A bar from the centre of [x0, x1]: right and green for a positive reward, left and red for a
        negative one, its length the reward over 10 of the half width."""
        half = (x1 - x0) // 2
        mid = x0 + half
        _clip_box(img, mid - 1, top, mid + 1, bottom, REWARD_ZERO)
        if reward and half > 0:
            length = max(3, round(min(1.0, abs(reward) / 10.0) * half))
            if reward > 0:
                _clip_box(img, mid + 1, top + 6, mid + 1 + length, bottom - 6, REWARD_POS)
            else:
                _clip_box(img, mid - 1 - length, top + 6, mid - 1, bottom - 6, REWARD_NEG)

    @staticmethod
    def _q_row(top: int, state: int | None, q_row: FloatArray | None) -> list[Text]:
        """``Q(state 40, a): forward +1.234  left ...``, the greedy action's value (the next action) lit."""
        if q_row is None:
            return []
        values = [float(v) for v in q_row]
        best = max(values)
        head = f"Q(state {state if state is not None else '-'}, a), next greedy lit:"
        texts: list[Text] = [(6, top, head, TEXT)]
        x = 6 + text_px(head) + 10
        for a, value in enumerate(values):
            text = f"{action_name(a)} {value:+.3f}"
            texts.append((x, top, text, ACTION_ON if value == best and any(values) else TEXT))
            x += text_px(text) + 16
        if not any(values):
            texts.append((x, top, "(all zero: never updated)", TEXT))
        return texts

    def _draw_legend(self, base: RGBArray) -> None:
        """Two legend rows into ``base`` (drawn once): the regions' colours and bounds, the classes'
        colours and thresholds, the trail, the robot, the band's arcs."""
        rows: list[list[tuple[tuple[int, int, int], str]]] = [[], []]
        b = self.regions.bounds_deg
        for i in range(self.n_regions):
            reward = " (reward region)" if i == self.reward_region else ""
            rows[0].append(
                (REGION_COLOURS[i % len(REGION_COLOURS)], f"R{i + 1} {b[i]:g}..{b[i + 1]:g}°{reward}")
            )
        low, high = self.regions.low_m, self.regions.high_m
        rows[1] += [(CLASS_COLOURS[0], f"L LOW < {low:g} m"), (CLASS_COLOURS[1], "G GOOD"),
                    (CLASS_COLOURS[2], f"H HIGH > {high:g} m"), (WEDGE, "band arcs"), (TRAIL, "trail"),
                    (BODY, "robot")]  # fmt: skip
        texts: list[Text] = []
        for row, (title, items) in zip(
            ROW_PX[2:], (("beams, regions:", rows[0]), ("classes:", rows[1])), strict=True
        ):
            top = self.map_h + row
            texts.append((6, top, title, TEXT))
            x = 6 + text_px("beams, regions:") + 10
            for colour, label in items:
                _clip_box(base, x, top + 3, x + 11, top + 14, colour)
                texts.append((x + 15, top, label, TEXT))
                x += 15 + text_px(label) + 14
        draw_texts(base, texts)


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
