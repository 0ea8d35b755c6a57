"""Greedy rollouts of a policy from seeded start poses, and what they show."""

from __future__ import annotations

from dataclasses import dataclass, field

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
    classes = np.array([task.encoder.reward_class(int(x)) for x in st], dtype=np.int64)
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
