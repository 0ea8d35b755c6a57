"""Greedy rollouts of a policy from seeded start poses, and what they show."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent.policy import Policy
from wallfollow.config import Config
from wallfollow.task.encoding import GOOD, HIGH
from wallfollow.task.task import WallFollowTask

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


def save_rollouts(path: Path, rollouts: list[Rollout]) -> None:
    """The trajectories as one ``.npz`` (no pickle): concatenated arrays plus per-rollout offsets."""
    from wallfollow.run.rundir import save_npz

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
