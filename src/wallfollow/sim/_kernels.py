"""The simulator's numba kernels: ray casting, footprint collision, batched kinematics and range classes.

Kernels do arithmetic on arrays and scalars only; the plain-Python wrappers in ``sim/grid``, ``sim/laser``
and ``sim/world`` validate, allocate and document. Every kernel takes N robots. No kernel here calls one of
another file (numba's on-disk cache is keyed on the file); the plain-Python oracles are in ``tests/naive.py``.

Grid conventions shared by every kernel: ``free[iy, ix] == 0`` is True for an obstacle cell; cell (ix, iy)
covers x in [origin_x + ix*res, origin_x + (ix+1)*res) and likewise y (row 0 is the lowest y). Outside the
grid is free space. ``clear_lb[iy, ix]`` is a lower bound [m] on the distance from any point of the cell to
any obstacle cell, which lets a ray skip through free space in one step (sphere tracing) instead of visiting
every cell; the traversal that finds the hit is an exact Amanatides-Woo walk, so the hit distance is the
exact distance to the boundary of the first obstacle cell on the ray.

The fast state path (:func:`step_and_classify`) and the full scan (:func:`scan`) call the same
:func:`_trace` for the same beam; a beam's cut-off only decides when tracing stops, never which cells are
visited, so a hit within the cut-off has bit-identical distance in both. That is why the fast path equals
discretising the full scan exactly (the sonar's class, :func:`_sonar_class`, equals its rays' :func:`scan`).
Kernels that allocate nothing compile without numba's runtime (``_no_runtime``), so without reference
counts: two atomic updates per array argument of each inlined or called function, a tenth of a step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
from numba import njit

_INF = math.inf
_TWO_PI = 2.0 * math.pi
_F = TypeVar("_F", bound=Callable[..., Any])


# Compile-time options of every kernel here: numba's on-disk cache, and no C-callable wrapper (nothing
# takes a kernel's address; numba builds one per compiled function unless told not to).
_OPTIONS: dict[str, Any] = {"cache": True, "no_cfunc_wrapper": True}


def _compiled(fn: _F, **options: Any) -> _F:
    """``njit`` with the options above and ``options``."""
    chosen: dict[str, Any] = {**_OPTIONS, **options}
    return cast(_F, njit(**chosen)(fn))


def _no_runtime(fn: _F) -> _F:
    """``njit(cache=True)`` without numba's runtime (option ``_nrt``), for kernels that allocate nothing."""
    return _compiled(fn, _nrt=False)


def _inner(fn: _F) -> _F:
    """:func:`_no_runtime` for a function that only compiled code calls: without the wrapper numba builds
    for calls from Python, whose unboxing of every argument costs compile time and nothing else."""
    return _compiled(fn, _nrt=False, no_cpython_wrapper=True)


_SPHERE_MIN_CELLS = 1.0  # sphere-trace only where the free radius exceeds this many cells
_SPHERE_MARGIN_CELLS = 0.1  # stop this far short of the free radius
_DDA_EXIT_CELLS = 2.5  # leave the cell walk for sphere tracing where the free radius exceeds this


@njit(cache=True, inline="always")
def _trace(
    free: np.ndarray, res: float, gx: float, gy: float, c: float, s: float, t_max_cells: float,
    t_start_cells: float, boxed: bool,
) -> float:  # fmt: skip
    """Distance [cells] from (gx, gy) [cells] along unit direction (c, s) to the first obstacle cell.

    Returns inf if there is none within ``t_max_cells``. (gx, gy) are grid coordinates: metres from the
    grid origin divided by the resolution. ``t_start_cells`` is a distance known to be free of obstacles
    in every direction (:func:`_free_start`), shared by all beams of one scan. ``boxed``: the disc of
    radius ``t_max_cells`` around (gx, gy) lies inside the grid more than a cell deep (:func:`_boxed`),
    so the ray cannot leave the grid before its end and the clipping to the grid box is skipped.

    One piece on purpose (longer than our functions usually are): the sphere phase and the cell phase
    hand each other the ray's position (t, ix, iy) every few cells, in the simulator's innermost loop;
    as two functions that state would cross a call boundary at every hand-over.
    """
    ny, nx = free.shape
    # Per-ray constants of the cell walk (the ray length per cell crossed), computed when first needed:
    # a ray through open space never walks cells, and its divisions are saved.
    inv_c = inv_s = 0.0
    walked = False
    t_out = _INF
    if not boxed:
        # The part of the ray inside the grid box [0, nx] x [0, ny] (slab method).
        inv_c = 1.0 / c if c != 0.0 else _INF
        inv_s = 1.0 / s if s != 0.0 else _INF
        walked = True
        t_in = 0.0
        if c > 0.0:
            t_in = max(t_in, -gx * inv_c)
            t_out = min(t_out, (nx - gx) * inv_c)
        elif c < 0.0:
            t_in = max(t_in, (nx - gx) * inv_c)
            t_out = min(t_out, -gx * inv_c)
        elif gx < 0.0 or gx >= nx:
            return _INF
        if s > 0.0:
            t_in = max(t_in, -gy * inv_s)
            t_out = min(t_out, (ny - gy) * inv_s)
        elif s < 0.0:
            t_in = max(t_in, (ny - gy) * inv_s)
            t_out = min(t_out, -gy * inv_s)
        elif gy < 0.0 or gy >= ny:
            return _INF
        if t_in > t_out or t_in > t_max_cells:
            return _INF
        t = max(t_in, t_start_cells)
    else:
        t = t_start_cells  # t_in is 0 inside the box, and t_start_cells >= 0
    if t > t_max_cells or t >= t_out:
        return _INF
    step_x = 1 if c > 0.0 else (-1 if c < 0.0 else 0)
    step_y = 1 if s > 0.0 else (-1 if s < 0.0 else 0)
    while True:
        # Sphere phase: jump through the free disc around the current point.
        px = gx + t * c
        py = gy + t * s
        # Inside the box px, py lie in [0, n] up to rounding, where truncation is the floor.
        ix = min(max(int(px), 0), nx - 1)
        iy = min(max(int(py), 0), ny - 1)
        v = free[iy, ix]
        if v == 0:
            return t
        free_cells = v - 1.0
        if free_cells > _SPHERE_MIN_CELLS:
            t += free_cells - _SPHERE_MARGIN_CELLS
            if t > t_max_cells or t >= t_out:
                return _INF
            continue

        # Cell phase: exact Amanatides-Woo walk from the current cell.
        if not walked:
            inv_c = 1.0 / c if c != 0.0 else _INF
            inv_s = 1.0 / s if s != 0.0 else _INF
            walked = True
        dt_x = abs(inv_c)
        dt_y = abs(inv_s)
        t_next_x = t + (ix + (1 if c > 0.0 else 0) - px) * inv_c if step_x != 0 else _INF
        t_next_y = t + (iy + (1 if s > 0.0 else 0) - py) * inv_s if step_y != 0 else _INF
        while True:
            if t_next_x < t_next_y:
                t = t_next_x
                ix += step_x
                t_next_x += dt_x
            else:
                t = t_next_y
                iy += step_y
                t_next_y += dt_y
            if t > t_max_cells or ix < 0 or ix >= nx or iy < 0 or iy >= ny:
                return _INF
            v = free[iy, ix]
            if v == 0:
                return t
            if v - 1.0 > _DDA_EXIT_CELLS:
                break


@njit(cache=True, inline="always")
def _boxed(free: np.ndarray, gx: float, gy: float, t_max_cells: float) -> bool:
    """Whether every ray of at most ``t_max_cells`` from (gx, gy) [cells] stays more than a cell inside
    the grid (then :func:`_trace` need not clip rays to it)."""
    ny, nx = free.shape
    return t_max_cells + 1.0 < gx < nx - t_max_cells - 1.0 and t_max_cells + 1.0 < gy < ny - t_max_cells - 1.0


@njit(cache=True, inline="always")
def _free_start(free: np.ndarray, gx: float, gy: float) -> float:
    """How far [cells] every ray from (gx, gy) [cells] may start: the free radius there, less the margin."""
    ny, nx = free.shape
    if 0.0 <= gx < nx and 0.0 <= gy < ny:
        v = free[int(gy), int(gx)]
        if v - 1.0 > _SPHERE_MIN_CELLS:
            return v - 1.0 - _SPHERE_MARGIN_CELLS
    return 0.0


@_no_runtime
def cast_rays(
    free: np.ndarray, res: float, origin_x: float, origin_y: float,
    starts: np.ndarray, angles: np.ndarray, max_range_m: float, out: np.ndarray,
) -> None:  # fmt: skip
    """Range [m] of each ray ``starts[i]`` [m] at ``angles[i]`` [rad], capped at ``max_range_m``."""
    t_max = max_range_m / res
    for i in range(starts.shape[0]):
        gx = (starts[i, 0] - origin_x) / res
        gy = (starts[i, 1] - origin_y) / res
        t0 = _free_start(free, gx, gy)
        t = _trace(free, res, gx, gy, math.cos(angles[i]), math.sin(angles[i]), t_max, t0, False)
        out[i] = min(t * res, max_range_m)


@_no_runtime
def scan(
    free: np.ndarray, res: float, origin_x: float, origin_y: float,
    poses: np.ndarray, mount: np.ndarray, beam_cos: np.ndarray, beam_sin: np.ndarray,
    max_range_m: float, out: np.ndarray,
) -> None:  # fmt: skip
    """Full laser scan: ``out[n, b]`` = range [m] of beam b for robot pose ``poses[n]`` = (x, y, theta).

    ``mount`` = (x [m], y [m]) of the laser in the robot frame; ``beam_cos``/``beam_sin`` are the beam
    directions relative to the robot heading (mount yaw included).
    """
    t_max = max_range_m / res
    for n in range(poses.shape[0]):
        ct = math.cos(poses[n, 2])
        st = math.sin(poses[n, 2])
        gx = (poses[n, 0] + mount[0] * ct - mount[1] * st - origin_x) / res
        gy = (poses[n, 1] + mount[0] * st + mount[1] * ct - origin_y) / res
        t0 = _free_start(free, gx, gy)
        boxed = _boxed(free, gx, gy, t_max)
        for b in range(beam_cos.shape[0]):
            c = beam_cos[b] * ct - beam_sin[b] * st
            s = beam_sin[b] * ct + beam_cos[b] * st
            t = _trace(free, res, gx, gy, c, s, t_max, t0, boxed)
            out[n, b] = min(t * res, max_range_m)


@_inner  # not inlined: laser and sonar (_sonar_class) share one copy
def _classify_one(
    free: np.ndarray, res: float, origin_x: float, origin_y: float,
    x: float, y: float, theta: float,
    mount: np.ndarray, beam_cos: np.ndarray, beam_sin: np.ndarray,
    region_of_beam: np.ndarray, max_range_m: float, low_m: float, high_m: float, region_min: np.ndarray,
    out_row: np.ndarray,
) -> None:  # fmt: skip
    """Each region's class of its minimum range: 0 (< low_m), 1 (within [low_m, high_m]), 2 (> high_m)."""
    n_regions = out_row.shape[0]
    cutoff_m = min(high_m, max_range_m)
    # What a region reads when no beam hits within the cut-off: beyond high_m, or a max-range reading.
    if max_range_m > high_m:
        miss_class = 2
    elif max_range_m < low_m:
        miss_class = 0
    else:
        miss_class = 1
    ct = math.cos(theta)
    st = math.sin(theta)
    lx = x + mount[0] * ct - mount[1] * st
    ly = y + mount[0] * st + mount[1] * ct
    gx = (lx - origin_x) / res
    gy = (ly - origin_y) / res
    ny, nx = free.shape
    ix = int(math.floor(gx))
    iy = int(math.floor(gy))
    if 0 <= ix < nx and 0 <= iy < ny and (free[iy, ix] - 1.0) * res > cutoff_m + res:
        for r in range(n_regions):
            out_row[r] = miss_class
        return
    for r in range(n_regions):
        region_min[r] = _INF
    cutoff_cells = cutoff_m / res
    t0 = _free_start(free, gx, gy)
    boxed = _boxed(free, gx, gy, cutoff_cells)  # every beam's bound is at most the cut-off
    low_cells = low_m / res
    # Once a region reads within [low_m, high_m], a nearer beam changes its class only by reading below
    # low_m, so the rest of its beams are traced no further than that (a hair further, so that rounding
    # of cells to metres decides every class exactly as the full minimum would).
    low_bound_cells = low_cells * (1.0 + 1e-9)
    for b in range(beam_cos.shape[0]):
        r = region_of_beam[b]
        if r < 0 or region_min[r] < low_cells:
            continue
        bound = region_min[r] if region_min[r] < cutoff_cells else cutoff_cells
        if bound > low_bound_cells and region_min[r] < _INF:
            bound = low_bound_cells
        if t0 > bound:  # the free disc around the laser reaches past the bound: no hit (as _trace finds)
            continue
        c = beam_cos[b] * ct - beam_sin[b] * st
        s = beam_sin[b] * ct + beam_cos[b] * st
        t = _trace(free, res, gx, gy, c, s, bound, t0, boxed)
        if t < region_min[r]:
            region_min[r] = t
    for r in range(n_regions):
        if region_min[r] == _INF:
            out_row[r] = miss_class
        else:
            reading_m = min(region_min[r] * res, max_range_m)
            if reading_m < low_m:
                out_row[r] = 0
            elif reading_m > high_m:
                out_row[r] = 2
            else:
                out_row[r] = 1


@njit(cache=True, inline="always")
def _sonar_class(
    res: float, origin_x: float, origin_y: float, x: float, y: float, theta: float, sonar: Any,
    region_min: np.ndarray,
) -> int:  # fmt: skip
    """1 (near) if a transducer of ``sonar`` reads below near_m at (x, y, theta), else 2 (between) if one
    reads at most clear_m > near_m, else 0 (clear): each a laser of one beam from its own pose, LOW below
    near_m, HIGH above clear_m, in the sonar's layer. ``sonar`` = (that layer's free radius, on the laser's
    frame; origins (K, 2) [m], cos, sin (K,), region [0], max range, near_m, clear_m, buf)."""
    free, origins, sonar_cos, sonar_sin, one_region, max_range_m, near_m, clear_m, one_class = sonar
    out = 0
    for k in range(origins.shape[0]):
        _classify_one(
            free, res, origin_x, origin_y, x, y, theta, origins[k], sonar_cos[k : k + 1],
            sonar_sin[k : k + 1], one_region, max_range_m, near_m, clear_m, region_min, one_class,
        )  # fmt: skip
        if one_class[0] == 0:
            return 1
        if one_class[0] == 1 and clear_m > near_m:  # without hysteresis a reading of near_m is clear
            out = 2
    return out


@njit(cache=True, inline="always")
def _segment_hits(free: np.ndarray, ax: float, ay: float, bx: float, by: float) -> bool:
    """True if the segment a-b [cells] passes through any obstacle cell (supercover walk)."""
    ny, nx = free.shape
    ix = int(math.floor(ax))
    iy = int(math.floor(ay))
    end_x = int(math.floor(bx))
    end_y = int(math.floor(by))
    dx = bx - ax
    dy = by - ay
    if dx > 0.0:
        step_x = 1
        t_next_x = (ix + 1 - ax) / dx
        dt_x = 1.0 / dx
    elif dx < 0.0:
        step_x = -1
        t_next_x = (ix - ax) / dx
        dt_x = -1.0 / dx
    else:
        step_x = 0
        t_next_x = _INF
        dt_x = _INF
    if dy > 0.0:
        step_y = 1
        t_next_y = (iy + 1 - ay) / dy
        dt_y = 1.0 / dy
    elif dy < 0.0:
        step_y = -1
        t_next_y = (iy - ay) / dy
        dt_y = -1.0 / dy
    else:
        step_y = 0
        t_next_y = _INF
        dt_y = _INF
    n_steps = abs(end_x - ix) + abs(end_y - iy)
    for _ in range(n_steps + 1):
        if 0 <= ix < nx and 0 <= iy < ny and free[iy, ix] == 0:
            return True
        if t_next_x < t_next_y:
            ix += step_x
            t_next_x += dt_x
        else:
            iy += step_y
            t_next_y += dt_y
    return False


@njit(cache=True, inline="always")
def _collides(
    free: np.ndarray, res: float, origin_x: float, origin_y: float,
    x: float, y: float, ct: float, st: float,
    footprint: np.ndarray, radius_m: float,
) -> bool:  # fmt: skip
    """True if the footprint's boundary at pose (x, y, theta) touches an obstacle cell, or its origin does;
    ``ct``, ``st`` = cos(theta), sin(theta), which the caller has.

    Obstacle cells wholly inside the footprint are not looked for: a robot that starts clear and moves no
    footprint point more than half a cell per sub-step cannot get one inside without crossing the
    boundary first (the movement kernel relies on this; :func:`collides` adds the interior test).
    """
    ny, nx = free.shape
    gx = (x - origin_x) / res
    gy = (y - origin_y) / res
    ix = int(math.floor(gx))
    iy = int(math.floor(gy))
    inside = 0 <= ix < nx and 0 <= iy < ny
    if inside:
        if free[iy, ix] == 0:
            return True
        if (free[iy, ix] - 1.0) * res > radius_m:
            return False
    k = footprint.shape[0]
    px = gx + (footprint[k - 1, 0] * ct - footprint[k - 1, 1] * st) / res
    py = gy + (footprint[k - 1, 0] * st + footprint[k - 1, 1] * ct) / res
    for i in range(k):
        qx = gx + (footprint[i, 0] * ct - footprint[i, 1] * st) / res
        qy = gy + (footprint[i, 0] * st + footprint[i, 1] * ct) / res
        if not _edge_clear(free, px, py, footprint, i, k, res) and _segment_hits(free, px, py, qx, qy):
            return True
        px = qx
        py = qy
    return False


@njit(cache=True, inline="always")
def _edge_clear(
    free: np.ndarray, px: float, py: float, footprint: np.ndarray, i: int, k: int, res: float
) -> bool:
    """True where the distance field proves footprint edge i-1 -> i, starting at (px, py) [cells], clear
    of obstacle cells: its start cell's clearance exceeds the edge's length, so every point of the edge
    lies in that free disc (and :func:`_segment_hits` would find nothing)."""
    ny, nx = free.shape
    ix = int(math.floor(px))
    iy = int(math.floor(py))
    if not (0 <= ix < nx and 0 <= iy < ny):
        return False
    ex = footprint[i, 0] - footprint[i - 1 if i > 0 else k - 1, 0]
    ey = footprint[i, 1] - footprint[i - 1 if i > 0 else k - 1, 1]
    return free[iy, ix] - 1.0 > math.sqrt(ex * ex + ey * ey) / res


@njit(cache=True, inline="always")
def _interior_hits(free: np.ndarray, poly: np.ndarray) -> bool:
    """True if any obstacle cell has its centre inside the polygon ``poly`` (K, 2) [cells] (scanline).

    Together with the boundary walk this makes a collision test exact for cells lying wholly inside.
    """
    ny, nx = free.shape
    k = poly.shape[0]
    y_lo = max(int(math.floor(poly[:, 1].min() - 0.5)), 0)
    y_hi = min(int(math.ceil(poly[:, 1].max() - 0.5)), ny - 1)
    xs = np.empty(k)
    for iy in range(y_lo, y_hi + 1):
        yc = iy + 0.5
        m = 0
        for i in range(k):
            ax, ay = poly[i - 1, 0], poly[i - 1, 1]
            bx, by = poly[i, 0], poly[i, 1]
            if (ay <= yc) != (by <= yc):
                xs[m] = ax + (yc - ay) * (bx - ax) / (by - ay)
                m += 1
        xs[:m] = np.sort(xs[:m])
        for j in range(0, m - 1, 2):
            x_lo = max(int(math.ceil(xs[j] - 0.5)), 0)
            x_hi = min(int(math.floor(xs[j + 1] - 0.5)), nx - 1)
            for ix in range(x_lo, x_hi + 1):
                if free[iy, ix] == 0:
                    return True
    return False


@_compiled
def collides(
    free: np.ndarray, res: float, origin_x: float, origin_y: float,
    poses: np.ndarray, footprint: np.ndarray, radius_m: float, out: np.ndarray,
) -> None:  # fmt: skip
    """``out[n]`` = True if the footprint at ``poses[n]`` overlaps an obstacle cell (exact, interior too)."""
    poly = np.empty_like(footprint)
    for n in range(poses.shape[0]):
        x, y, th = poses[n, 0], poses[n, 1], poses[n, 2]
        ct, st = math.cos(th), math.sin(th)
        hit = _collides(free, res, origin_x, origin_y, x, y, ct, st, footprint, radius_m)
        if not hit and _near_obstacle(free, res, origin_x, origin_y, x, y, radius_m):
            for i in range(footprint.shape[0]):
                poly[i, 0] = (x + footprint[i, 0] * ct - footprint[i, 1] * st - origin_x) / res
                poly[i, 1] = (y + footprint[i, 0] * st + footprint[i, 1] * ct - origin_y) / res
            hit = _interior_hits(free, poly)
        out[n] = hit


@njit(cache=True, inline="always")
def _near_obstacle(
    free: np.ndarray, res: float, origin_x: float, origin_y: float, x: float, y: float, radius_m: float
) -> bool:
    """False only where the distance field proves no obstacle within ``radius_m`` of (x, y) [m]."""
    ny, nx = free.shape
    ix = int(math.floor((x - origin_x) / res))
    iy = int(math.floor((y - origin_y) / res))
    return not (0 <= ix < nx and 0 <= iy < ny and (free[iy, ix] - 1.0) * res > radius_m)


@njit(cache=True, inline="always")
def wrap_angle(a: float) -> float:
    """Angle [rad] wrapped to [-pi, pi): ``(a + pi) % (2 pi) - pi``. The remainder of a value already in
    [0, 2 pi) is that value exactly, so it is only computed outside (a library call, once per cycle)."""
    shifted = a + math.pi
    if not 0.0 <= shifted < _TWO_PI:
        shifted = shifted % _TWO_PI
    return shifted - math.pi


@njit(cache=True, inline="always")
def _move_one(
    free: np.ndarray, res: float, origin_x: float, origin_y: float,
    pose: np.ndarray, v_mps: float, w_radps: float, dt_s: float, cycles: int, footprint: np.ndarray,
    radius_m: float, max_substep_m: float, collide: bool,
) -> bool:  # fmt: skip
    """Advance one robot ``cycles`` control cycles in place; True if it stalled.

    Unicycle kinematics integrated exactly. A cycle is split into sub-steps that move no footprint point
    more than ``max_substep_m``; if any sub-step's footprint touches an obstacle, the whole cycle's move is
    undone (Stage's stall) and, the command being the same, every later cycle would stall again.
    """
    sweep_m = (abs(v_mps) + abs(w_radps) * radius_m) * dt_s
    n_sub = max(1, int(math.ceil(sweep_m / max_substep_m)))
    h = dt_s / n_sub
    x = pose[0]
    y = pose[1]
    th = pose[2]
    for _ in range(cycles):
        nx_ = x
        ny_ = y
        nth = th
        c, s = math.cos(nth), math.sin(nth)  # of nth, carried from sub-step to sub-step
        for _ in range(n_sub):
            if abs(w_radps) > 1e-12:
                th2 = nth + w_radps * h
                c2, s2 = math.cos(th2), math.sin(th2)
                nx_ += v_mps / w_radps * (s2 - s)
                ny_ -= v_mps / w_radps * (c2 - c)
                nth, c, s = th2, c2, s2
            else:
                nx_ += v_mps * h * c
                ny_ += v_mps * h * s
            if collide and _collides(free, res, origin_x, origin_y, nx_, ny_, c, s, footprint, radius_m):
                pose[0], pose[1], pose[2] = x, y, th
                return True
        x = nx_
        y = ny_
        th = wrap_angle(nth)
    pose[0], pose[1], pose[2] = x, y, th
    return False


@_no_runtime
def move(
    free: np.ndarray, res: float, origin_x: float, origin_y: float,
    poses: np.ndarray, commands: np.ndarray, dt_s: float, cycles: int, footprint: np.ndarray,
    radius_m: float, max_substep_m: float, collide: bool,
    stalled: np.ndarray,
) -> None:  # fmt: skip
    """Batched kinematics with stall: move every robot ``cycles`` cycles of ``dt_s`` under its command."""
    for n in range(poses.shape[0]):
        stalled[n] = _move_one(
            free, res, origin_x, origin_y,
            poses[n], commands[n, 0], commands[n, 1], dt_s, cycles, footprint, radius_m, max_substep_m,
            collide,
        )  # fmt: skip


@_no_runtime
def step_and_classify(
    free_body: np.ndarray, free: np.ndarray, res: float, origin_x: float, origin_y: float,
    poses: np.ndarray, commands: np.ndarray, dt_s: float, cycles: int, footprint: np.ndarray,
    radius_m: float, max_substep_m: float, collide: bool,
    mount: np.ndarray, beam_cos: np.ndarray, beam_sin: np.ndarray,
    region_of_beam: np.ndarray, max_range_m: float, low_m: float, high_m: float, sonar: Any,
    robots: np.ndarray, stalled: np.ndarray, classes: np.ndarray, region_min: np.ndarray,
) -> None:  # fmt: skip
    """One learning step for the robots at ``robots``: move ``cycles`` cycles in the body layer
    ``free_body``, then the fast state path in the laser layer ``free`` (one frame); others stay put.
    With ``sonar`` (not None: numba compiles its branch only then; it carries the sonar's own layer) its
    class is the last column. ``region_min``: scratch of one float per region or more."""
    for j in range(robots.shape[0]):
        n = robots[j]
        stalled[n] = _move_one(
            free_body, res, origin_x, origin_y,
            poses[n], commands[n, 0], commands[n, 1], dt_s, cycles, footprint, radius_m, max_substep_m,
            collide,
        )  # fmt: skip
        x, y, th = poses[n, 0], poses[n, 1], poses[n, 2]
        row = classes[n] if sonar is None else classes[n, : classes.shape[1] - 1]
        _classify_one(
            free, res, origin_x, origin_y, x, y, th, mount, beam_cos, beam_sin,
            region_of_beam, max_range_m, low_m, high_m, region_min, row,
        )  # fmt: skip
        if sonar is not None:
            classes[n, classes.shape[1] - 1] = _sonar_class(
                res, origin_x, origin_y, x, y, th, sonar, region_min
            )
