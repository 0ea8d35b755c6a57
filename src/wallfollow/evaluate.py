"""Greedy rollouts of a policy from seeded start poses, and what they show."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent.policy import Policy
from wallfollow.config import Config
from wallfollow.encoding import GOOD, HIGH
from wallfollow.task import WallFollowTask

EVAL_SEED_OFFSET = 1_000_003  # evaluation starts never share a stream with training seeds


@dataclass
class Rollout:
    """One evaluation episode: poses at every state, states, actions and how it ended."""

    poses: NDArray[np.float64]  # (steps + 1, 3): x [m], y [m], theta [rad]
    states: NDArray[np.int64]  # (steps + 1,)
    actions: NDArray[np.int64]  # (steps,)
    rewards: NDArray[np.float64]  # (steps,)
    end: str
    sim_s: float
    distance_m: float
    reward_region_good: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=np.bool_))
    reward_region_high: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=np.bool_))
    state_s: float = 0.25

    @property
    def survival_s(self) -> float:
        """Time [s] to a stall or to losing the wall, or the whole run if neither happened.

        The wall is lost when the reward region's final unbroken run of HIGH readings began; the task
        only ends the episode ``lost_wall_s`` later, and that wait is not counted as following the wall.
        """
        if self.end != "lost_wall":
            return self.sim_s
        high = self.reward_region_high
        k = high.size
        while k > 0 and high[k - 1]:
            k -= 1
        return k * self.state_s


def rollout(
    task: WallFollowTask, policy: Policy, rng: np.random.Generator, start: NDArray[np.float64] | None = None
) -> Rollout:
    """Run ``policy`` from ``start`` (or a sampled start) until the task ends the episode."""
    s = task.reset(rng, start)
    poses = [task.pose]
    states = [s]
    actions: list[int] = []
    rewards: list[float] = []
    while True:
        a = policy.act(s, rng)
        step = task.step(a)
        actions.append(a)
        rewards.append(step.reward)
        poses.append(task.pose)
        states.append(step.state)
        s = step.state
        if step.terminated or step.truncated:
            break
    st = np.asarray(states, dtype=np.int64)
    classes = task.encoder.reward_classes[st]
    return Rollout(
        np.asarray(poses), st, np.asarray(actions, dtype=np.int64), np.asarray(rewards), step.end,
        task.sim_s, task.distance_m, classes[1:] == GOOD, classes == HIGH, task.state_s,
    )  # fmt: skip


def evaluation_starts(task: WallFollowTask, episodes: int, seed: int) -> NDArray[np.float64]:
    """``episodes`` start poses from the evaluation seed (independent of any training seed)."""
    return task.starts.sample(np.random.default_rng(seed + EVAL_SEED_OFFSET), episodes)


def evaluate_policy(
    cfg: Config, policy: Policy, world: str, episodes: int = 10, max_s: float = 120.0, seed: int = 0
) -> list[Rollout]:
    """``episodes`` greedy rollouts in ``world`` from the evaluation seed's start poses."""
    task = WallFollowTask(cfg, world, max_s)
    starts = evaluation_starts(task, episodes, seed)
    out = []
    for i, start in enumerate(starts):
        rng = np.random.default_rng([seed + EVAL_SEED_OFFSET, i])  # tie-breaks, per episode
        out.append(rollout(task, policy, rng, start))
    return out


def clean_follower(rollouts: list[Rollout], min_no_stall: int = 8, min_good: float = 0.7) -> bool:
    """The learning criterion: no stall in at least ``min_no_stall`` rollouts and the reward region
    GOOD for at least ``min_good`` of all their states."""
    no_stall = sum(r.end != "stall" for r in rollouts)
    states = sum(r.reward_region_good.size for r in rollouts)
    good = sum(int(r.reward_region_good.sum()) for r in rollouts)
    return no_stall >= min_no_stall and states > 0 and good / states >= min_good


# ---------------------------------------------------------------------------------------------------------
# metrics

FORWARD, TURN_LEFT, TURN_RIGHT = 0, 1, 2
COVERAGE_RADIUS_M = 0.3  # a wall-line point counts as covered when a trajectory passes this close
WALL_LINE_SPACING_M = 0.1  # the wall-following line is sampled on a lattice this fine


def turn_switches(actions: NDArray[np.int64]) -> int:
    """Left <-> right changes in the sequence of turns (forward steps in between are skipped)."""
    turns = actions[(actions == TURN_LEFT) | (actions == TURN_RIGHT)]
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
    from scipy import ndimage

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
    from scipy.spatial import cKDTree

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


def save_rollouts(path: Path, rollouts: list[Rollout]) -> None:
    """The trajectories as one ``.npz`` (no pickle): concatenated arrays plus per-rollout offsets."""
    from wallfollow.rundir import save_npz

    def cat(arrays: list[NDArray[Any]], dtype: Any) -> NDArray[Any]:
        return np.concatenate(arrays).astype(dtype) if arrays else np.zeros(0, dtype)

    save_npz(
        path,
        poses=cat([r.poses for r in rollouts], np.float64).reshape(-1, 3),
        states=cat([r.states for r in rollouts], np.int64),
        actions=cat([r.actions for r in rollouts], np.int64),
        good=cat([r.reward_region_good for r in rollouts], np.bool_),
        steps=np.array([r.actions.size for r in rollouts], dtype=np.int64),
        ends=np.array([r.end for r in rollouts], dtype="U16"),
        sim_s=np.array([r.sim_s for r in rollouts], dtype=np.float64),
        distance_m=np.array([r.distance_m for r in rollouts], dtype=np.float64),
    )


def load_trajectories(path: Path) -> list[tuple[NDArray[np.float64], str]]:
    """(poses (steps + 1, 3), end) of every rollout saved by :func:`save_rollouts`."""
    with np.load(path, allow_pickle=False) as data:
        poses, steps, ends = data["poses"], data["steps"], data["ends"]
    bounds = np.concatenate([[0], np.cumsum(steps + 1)])
    return [(poses[bounds[i] : bounds[i + 1]], str(ends[i])) for i in range(steps.size)]
