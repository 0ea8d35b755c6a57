"""Greedy rollouts of a policy from seeded start poses, and what they show.

Greedy rollouts of Q tables run compiled (``run/_kernels.roll_out``), many robots at once: the K start
poses of one evaluation, and the tables of many seeds (:func:`evaluate_many`), are one batch. Any other
policy steps through the task one state at a time; both draw the same numbers in the same order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent.policy import GreedyPolicy, Policy
from wallfollow.config import Config
from wallfollow.errors import WallfollowError
from wallfollow.run import _kernels
from wallfollow.run.noise import NoiseAhead
from wallfollow.run.rundir import save_npz
from wallfollow.task.encoding import GOOD, HIGH, StateEncoder
from wallfollow.task.task import ENDS, WallFollowTask, WallFollowTasks

EVAL_SEED_OFFSET = 1_000_003  # evaluation starts never share a stream with training seeds
MAX_ROLLOUT_BYTES = 2**30  # trajectories of one batch of rollouts (48 bytes a state: 22 M states)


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
    """Run ``policy`` from ``start`` (or a sampled start) until the task ends the episode.

    A greedy policy runs compiled (:func:`greedy_rollouts`), any other step by step; both draw the same
    numbers from ``rng`` (start pose, laser noise, tie-breaks) in the same order.
    """
    if isinstance(policy, GreedyPolicy):
        poses = None if start is None else np.asarray(start, dtype=np.float64).reshape(1, 3)
        return greedy_rollouts(task.tasks, policy.q[None], np.zeros(1, dtype=np.int64), [rng], poses)[0]
    s = task.reset(rng, start)
    poses_seen = [task.pose]
    states = [s]
    actions: list[int] = []
    rewards: list[float] = []
    while True:
        a = policy.act(s, rng)
        step = task.step(a)
        actions.append(a)
        rewards.append(step.reward)
        poses_seen.append(task.pose)
        states.append(step.state)
        s = step.state
        if step.terminated or step.truncated:
            break
    st = np.asarray(states, dtype=np.int64)
    classes = task.encoder.reward_classes[st]
    return Rollout(
        np.asarray(poses_seen), st, np.asarray(actions, dtype=np.int64), np.asarray(rewards), step.end,
        task.sim_s, task.distance_m, classes[1:] == GOOD, classes == HIGH, task.state_s,
    )  # fmt: skip


def greedy_rollouts(
    tasks: WallFollowTasks,
    qs: NDArray[np.float64],
    table_of: NDArray[np.int64],
    rngs: Sequence[np.random.Generator],
    starts: NDArray[np.float64] | None = None,
) -> list[Rollout]:
    """One greedy rollout per robot of ``tasks``, robot n on table ``qs[table_of[n]]`` with its own
    generator ``rngs[n]`` (start pose if ``starts`` is None, laser noise, tie-breaks), all robots in one
    compiled loop that returns to Python only for a draw."""
    n = tasks.n_robots
    qs = np.ascontiguousarray(qs, dtype=np.float64)
    if table_of.shape != (n,) or len(rngs) != n or qs.ndim != 3 or qs.shape[1:] != tasks.rewards.shape[:2]:
        raise ValueError(
            f"need a table index and a generator per robot ({n}) and tables (M, states, actions)"
        )
    if table_of.size and not 0 <= int(table_of.min()) <= int(table_of.max()) < qs.shape[0]:
        raise ValueError(f"table indices must be in [0, {qs.shape[0]})")
    robots = np.arange(n, dtype=np.int64)
    s0 = tasks.reset(robots, rngs, starts)
    t_max = tasks.max_states
    record = (np.empty((n, t_max + 1, 3)), np.empty((n, t_max + 1), dtype=np.int64),
              np.empty((n, t_max), dtype=np.int64), np.empty((n, t_max)))  # fmt: skip
    record[0][:, 0], record[1][:, 0] = tasks.world.poses, s0
    picks, ties = np.full(n, -1, dtype=np.int64), np.zeros(n, dtype=np.int64)
    noise = NoiseAhead(n, tasks.world.laser.beams, tasks.cfg.laser.noise_std_m)
    ends = np.zeros(n, dtype=np.int64)
    args, greedy = tasks.kernel_args(), (np.asarray(qs), table_of.astype(np.int64), picks, ties)
    while robots.size:
        status = np.empty(robots.size, dtype=np.int64)
        _kernels.roll_out(args, greedy, noise.args, record, robots, status)
        for i, event in zip(robots.tolist(), status.tolist(), strict=True):
            if event == _kernels.NEED_NOISE:
                noise.draw(i, rngs[i])
                continue
            noise.settle(i, rngs[i])
            if event == _kernels.NEED_TIE:
                picks[i] = int(rngs[i].integers(int(ties[i])))
            else:
                ends[i] = event
        robots = robots[status < 0]
    return [_recorded(tasks, record, i, int(ends[i])) for i in range(n)]


def _recorded(tasks: WallFollowTasks, record: tuple[Any, ...], i: int, end: int) -> Rollout:
    """Robot i's rollout from the compiled loop's record."""
    steps = int(tasks.steps[i])
    poses, states = record[0][i, : steps + 1].copy(), record[1][i, : steps + 1].copy()
    actions, rewards = record[2][i, :steps].copy(), record[3][i, :steps].copy()
    classes = tasks.encoder.reward_classes[states]
    return Rollout(
        poses, states, actions, rewards, ENDS[end], steps * tasks.state_s, float(tasks.distance_m[i]),
        classes[1:] == GOOD, classes == HIGH, tasks.state_s,
    )  # fmt: skip


class RolloutRecorder:
    """Rollouts recorded step by step from a task that someone else drives (the viewer, for ``view --bag``).

    An episode cut short (restarted, or still running when the rollouts are asked for) ends with ``""``;
    one that never took a step is left out.
    """

    def __init__(self, encoder: StateEncoder, state_s: float) -> None:
        self.encoder = encoder
        self.state_s = state_s
        self.done: list[Rollout] = []
        self._poses: list[NDArray[np.float64]] = []
        self._states: list[int] = []
        self._actions: list[int] = []
        self._rewards: list[float] = []

    def begin(self, pose: NDArray[np.float64], state: int) -> None:
        """A new episode from ``pose`` (the one running, if any, ends cut short)."""
        self._finish("")
        self._poses, self._states = [np.array(pose, dtype=np.float64)], [int(state)]

    def step(self, action: int, reward: float, pose: NDArray[np.float64], state: int, end: str = "") -> None:
        """One state transition; a non-empty ``end`` ends the episode."""
        self._actions.append(int(action))
        self._rewards.append(float(reward))
        self._poses.append(np.array(pose, dtype=np.float64))
        self._states.append(int(state))
        if end:
            self._finish(end)

    def rollouts(self) -> list[Rollout]:
        """The episodes so far, the running one included."""
        running = self._rollout("") if self._actions else None
        return self.done + ([running] if running is not None else [])

    def _finish(self, end: str) -> None:
        if self._actions:
            self.done.append(self._rollout(end))
        self._poses, self._states, self._actions, self._rewards = [], [], [], []

    def _rollout(self, end: str) -> Rollout:
        poses = np.stack(self._poses)
        st = np.asarray(self._states, dtype=np.int64)
        classes = self.encoder.reward_classes[st]
        distance_m = float(np.hypot(*np.diff(poses[:, :2], axis=0).T).sum())
        return Rollout(
            poses, st, np.asarray(self._actions, dtype=np.int64), np.asarray(self._rewards), end,
            len(self._actions) * self.state_s, distance_m, classes[1:] == GOOD, classes == HIGH, self.state_s,
        )  # fmt: skip


def evaluation_starts(
    task: WallFollowTask | WallFollowTasks, episodes: int, seed: int
) -> NDArray[np.float64]:
    """``episodes`` start poses from the evaluation seed (independent of any training seed)."""
    return task.starts.sample(np.random.default_rng(seed + EVAL_SEED_OFFSET), episodes)


def evaluate_policy(
    cfg: Config, policy: Policy, world: str, episodes: int = 10, max_s: float = 120.0, seed: int = 0
) -> list[Rollout]:
    """``episodes`` greedy rollouts in ``world`` from the evaluation seed's start poses."""
    if isinstance(policy, GreedyPolicy):
        return evaluate_many(cfg, [policy.q], world, episodes, max_s, seed)[0]
    task = WallFollowTask(cfg, world, max_s)
    starts = evaluation_starts(task, episodes, seed)
    return [rollout(task, policy, _tie_breaks(seed, i), start) for i, start in enumerate(starts)]


def evaluate_many(
    cfg: Config,
    qs: Sequence[NDArray[np.float64]] | NDArray[np.float64],
    world: str,
    episodes: int = 10,
    max_s: float = 120.0,
    seed: int = 0,
) -> list[list[Rollout]]:
    """:func:`evaluate_policy` of the greedy policy of each table in ``qs`` (each (states, actions)), all
    rollouts in one batch: ``out[m]`` is bit for bit ``evaluate_policy(cfg, GreedyPolicy(qs[m]), ...)``."""
    tables = np.ascontiguousarray(np.asarray(qs, dtype=np.float64))
    if tables.ndim != 3:
        raise ValueError(
            f"qs must be tables of shape (states, actions), got an array of shape {tables.shape}"
        )
    m = tables.shape[0]
    tasks = WallFollowTasks(cfg, world, max_s, max(1, m * episodes))
    check_rollouts(m * episodes, tasks.max_states)
    starts = evaluation_starts(tasks, episodes, seed)
    if m * episodes == 0:
        return [[] for _ in range(m)]
    rngs = [_tie_breaks(seed, i) for _ in range(m) for i in range(episodes)]
    table_of = np.repeat(np.arange(m, dtype=np.int64), episodes)
    out = greedy_rollouts(tasks, tables, table_of, rngs, np.tile(starts, (m, 1)))
    return [out[k * episodes : (k + 1) * episodes] for k in range(m)]


def check_rollouts(n_rollouts: int, max_states: int) -> None:
    """Refuse, before their trajectories are allocated, more rollouts x states than the limit allows."""
    n_bytes = n_rollouts * (max_states + 1) * 48  # pose (24), state, action, reward (8 each)
    if n_bytes > MAX_ROLLOUT_BYTES:
        raise WallfollowError(
            f"{n_rollouts:,} rollouts of up to {max_states:,} states need {n_bytes:,} bytes of trajectories, "
            f"more than the limit of {MAX_ROLLOUT_BYTES:,}; evaluate fewer episodes or a shorter time cap"
        )


def _tie_breaks(seed: int, episode: int) -> np.random.Generator:
    """The generator of evaluation episode ``episode``: tie-breaks and laser noise."""
    return np.random.default_rng([seed + EVAL_SEED_OFFSET, episode])


def save_rollouts(path: Path, rollouts: list[Rollout]) -> None:
    """The trajectories as one ``.npz`` (no pickle): concatenated arrays plus per-rollout offsets."""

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
