"""What a set of greedy rollouts shows: the evaluation's metrics, the learning criterion, and the measures
of the paper's claims about the built-in worlds (office's top rooms and hallway, hospital's doors)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from importlib import resources
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import cKDTree

from wallfollow.run.evaluate import Rollout
from wallfollow.task.reward import LEFT, RIGHT


def clean_follower(rollouts: list[Rollout], min_cap_share: float = 0.8, min_good: float = 0.7) -> bool:
    """The learning criterion: at least ``min_cap_share`` of the rollouts run to the time cap (a stall and
    a lost wall both fail: 8 of 10) and the reward region is GOOD for at least ``min_good`` of all their
    states."""
    if not rollouts:
        return False
    capped = sum(r.end == "time" for r in rollouts)
    states = sum(r.reward_region_good.size for r in rollouts)
    good = sum(int(r.reward_region_good.sum()) for r in rollouts)
    return capped / len(rollouts) >= min_cap_share and states > 0 and good / states >= min_good


COVERAGE_RADIUS_M = 0.3  # a wall-line point counts as covered when a trajectory passes this close
WALL_LINE_SPACING_M = 0.1  # the wall-following line is sampled on a lattice this fine


def turn_switches(actions: NDArray[np.int64]) -> int:
    """Left <-> right changes in the sequence of turns (forward steps in between are skipped)."""
    turns = actions[(actions == LEFT) | (actions == RIGHT)]
    return int(np.count_nonzero(turns[1:] != turns[:-1]))


def wall_line_points(
    occupied: NDArray[np.bool_],
    resolution_m: float,
    origin_m: tuple[float, float],
    distance_m: float,
    spacing_m: float = WALL_LINE_SPACING_M,
) -> NDArray[np.float64]:
    """(N, 2) points [m] of the wall-following line: free cells ``distance_m`` (within a cell) from the
    nearest obstacle, thinned to one per ``spacing_m`` lattice square."""
    clearance = np.asarray(ndimage.distance_transform_edt(~occupied), dtype=np.float64) * resolution_m
    iy, ix = np.nonzero(~occupied & (np.abs(clearance - distance_m) <= resolution_m))
    xy = np.stack([origin_m[0] + (ix + 0.5) * resolution_m, origin_m[1] + (iy + 0.5) * resolution_m], 1)
    if xy.size == 0:
        return xy
    _, keep = np.unique(np.floor(xy / spacing_m).astype(np.int64), axis=0, return_index=True)
    out: NDArray[np.float64] = xy[np.sort(keep)]
    return out


def coverage(
    rollouts: list[Rollout], line: NDArray[np.float64], radius_m: float = COVERAGE_RADIUS_M
) -> float:
    """Share of the wall-line points that some trajectory passes within ``radius_m`` of."""
    if line.shape[0] == 0 or not rollouts:
        return 0.0
    tree = cKDTree(np.concatenate([r.poses[:, :2] for r in rollouts]))
    dist, _ = tree.query(line, k=1, distance_upper_bound=radius_m)
    return float(np.mean(np.isfinite(dist)))


def rollout_metrics(
    rollouts: list[Rollout], q: NDArray[np.float64], line: NDArray[np.float64] | None = None
) -> dict[str, float | int]:
    """The evaluation's numbers over a set of greedy rollouts (all pooled over rollouts):

    time_in_band       share of states with the reward region GOOD
    cap_share          share of rollouts that ran to the time cap: neither a stall nor a lost wall
    lost_walls         rollouts that lost the wall
    stalls_per_100m    stall endings per 100 m travelled
    mean_survival_s    mean time [s] to a stall or to losing the wall (the time cap if neither)
    coverage           share of the wall-following line passed within 0.3 m (NaN without ``line``)
    mean_speed_mps     distance over simulated time
    distance_m         mean distance [m] per rollout
    oscillation_per_m  left <-> right turn switches per metre travelled
    states_visited     distinct states seen
    zero_q_share       share of state visits to states whose Q row is all zero (the paper's "0 states")
    """
    good = np.concatenate([r.reward_region_good for r in rollouts]) if rollouts else np.zeros(0, bool)
    dist = sum(r.distance_m for r in rollouts)
    sim = sum(r.sim_s for r in rollouts)
    stalls = sum(r.end == "stall" for r in rollouts)
    states = np.concatenate([r.states for r in rollouts]) if rollouts else np.zeros(0, np.int64)
    zero_rows = ~np.any(q != 0.0, axis=1)
    switches = sum(turn_switches(r.actions) for r in rollouts)
    return {
        "rollouts": len(rollouts),
        "time_in_band": float(good.mean()) if good.size else 0.0,
        "cap_share": float(np.mean([r.end == "time" for r in rollouts])) if rollouts else 0.0,
        "lost_walls": int(sum(r.end == "lost_wall" for r in rollouts)),
        "stalls": int(stalls),
        "stalls_per_100m": 100.0 * stalls / dist if dist > 0 else float(stalls > 0) * math.inf,
        "mean_survival_s": float(np.mean([r.survival_s for r in rollouts])) if rollouts else 0.0,
        "coverage": coverage(rollouts, line) if line is not None else math.nan,
        "mean_speed_mps": dist / sim if sim > 0 else 0.0,
        "distance_m": dist / len(rollouts) if rollouts else 0.0,
        "oscillation_per_m": switches / dist if dist > 0 else 0.0,
        "states_visited": int(np.unique(states).size),
        "zero_q_share": float(zero_rows[states].mean()) if states.size else 0.0,
    }


def json_safe(metrics: dict[str, Any]) -> dict[str, Any]:
    """NaN and infinities as null, so the file is strict JSON."""
    return {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in metrics.items()}


# The two top rooms of office, in world coordinates [m] (map coordinates of tools/draw_worlds.py's
# _office minus half the 20 x 14 m size): room A clear x 0.2..6.5, room B clear x 13.5..19.8, both
# y 10.32..13.8 in map coordinates, either side of the narrow top hallway.
OFFICE_TOP_ROOMS = ((-9.8, 3.32, -3.5, 6.8), (3.5, 3.32, 9.8, 6.8))  # (x0, y0, x1, y1)
# The narrow top hallway of office: clear x 6.62..13.38, y 12.2..13.8 in map coordinates.
OFFICE_HALLWAY = (-3.38, 5.2, 3.38, 6.8)


# ---------------------------------------------------------------------------------------------------------
# measures of the paper's claims about the built-in worlds


def _in_rect(xy: NDArray[np.float64], rect: tuple[float, float, float, float]) -> NDArray[np.bool_]:
    x0, y0, x1, y1 = rect
    inside: NDArray[np.bool_] = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
    return inside


def hospital_doors() -> list[tuple[float, float, float, bool]]:
    """(x, y, width, along_x) in world coordinates [m] of hospital's doors, from the shipped doors file.

    ``sim/worlds/hospital.doors.json`` is written by ``tools/draw_worlds.py`` with the bitmap.
    """
    text = resources.files("wallfollow").joinpath("sim", "worlds", "hospital.doors.json").read_text("utf-8")
    return [(d["x_m"], d["y_m"], d["width_m"], bool(d["along_x"])) for d in json.loads(text)["doors"]]


def door_crossings(xy: NDArray[np.float64], doors: Sequence[tuple[float, float, float, bool]]) -> int:
    """Times the path ``xy`` (n, 2) crosses a door's gap (the wall's centre line within the opening)."""
    n = 0
    for x, y, width, along_x in doors:
        a, b = (xy[:, 1] - y, xy[:, 0]) if along_x else (xy[:, 0] - x, xy[:, 1])
        centre = x if along_x else y
        cross = np.nonzero(np.sign(a[:-1]) * np.sign(a[1:]) < 0)[0]
        if cross.size:
            t = a[cross] / (a[cross] - a[cross + 1])
            at = b[cross] + t * (b[cross + 1] - b[cross])
            n += int(np.count_nonzero(np.abs(at - centre) <= width / 2))
    return n


def _region_motion(
    rollouts: list[Any], rect: tuple[float, float, float, float], inside: bool
) -> tuple[float, float]:
    """(turn switches per metre, speed [m/s]) over the steps that start inside (or outside) ``rect``."""
    switches, dist, steps, state_s = 0, 0.0, 0, 0.25
    for r in rollouts:
        xy = r.poses[:, :2]
        mask = _in_rect(xy[:-1], rect) == inside
        seg = np.hypot(*(xy[1:] - xy[:-1]).T)
        switches += turn_switches(r.actions[mask])
        dist += float(seg[mask].sum())
        steps += int(mask.sum())
        state_s = r.state_s
    return (switches / dist if dist > 0 else math.nan, dist / (steps * state_s) if steps else math.nan)


def extra_metrics(
    world: str, rollouts: list[Any], doors: Sequence[tuple[float, float, float, bool]] | None
) -> dict[str, float]:
    """The claims' measures of the built-in worlds: office's top rooms and hallway, hospital's doors."""
    out: dict[str, float] = {}
    if world == "office":
        # only rollouts that start outside both top rooms can enter one
        outside = [
            r for r in rollouts if not any(_in_rect(r.poses[:1, :2], room).any() for room in OFFICE_TOP_ROOMS)
        ]
        entered = [any(_in_rect(r.poses[:, :2], room).any() for room in OFFICE_TOP_ROOMS) for r in outside]
        out["top_room_entry_share"] = float(np.mean(entered)) if entered else math.nan
        out["hallway_oscillation_per_m"], out["hallway_speed_mps"] = _region_motion(
            rollouts, OFFICE_HALLWAY, True
        )
        out["elsewhere_oscillation_per_m"], out["elsewhere_speed_mps"] = _region_motion(
            rollouts, OFFICE_HALLWAY, False
        )
    if world == "hospital" and doors is not None:
        passages = [door_crossings(r.poses[:, :2], doors) for r in rollouts]
        out["door_passage_share"] = float(np.mean([p > 0 for p in passages]))
        out["door_passages"] = float(np.mean(passages))
    return out


def evaluation_metrics(
    world: str,
    rollouts: list[Rollout],
    q: NDArray[np.float64],
    line: NDArray[np.float64],
    doors: Sequence[tuple[float, float, float, bool]] | None,
) -> dict[str, Any]:
    """Every metric of one greedy evaluation in ``world`` (a built-in name or a path): the rollout
    metrics against the wall-following ``line``, the world's own measures and ``clean_follower``."""
    metrics: dict[str, Any] = dict(rollout_metrics(rollouts, q, line))
    metrics.update(extra_metrics(world, rollouts, doors))
    metrics["clean_follower"] = clean_follower(rollouts)
    return metrics
