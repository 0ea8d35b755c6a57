"""The step-by-step loops: oracles of the compiled episodes (``run/_kernels``: ``learn`` and ``roll_out``).

One learner, one state per Python iteration, through the layers' own wrappers (``WallFollowTask.step``,
``EpsilonGreedyBehaviour.act``, ``Learner.update``, each tested against its own oracle), in the order the
textbook loop reads. ``train`` and the greedy rollouts must give the same bytes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent.algorithms import make_learner
from wallfollow.agent.base import Learner
from wallfollow.agent.behaviour import EpsilonGreedyBehaviour
from wallfollow.agent.policy import greedy_action
from wallfollow.config import Config, StageConfig
from wallfollow.run.evaluate import Rollout, rollout
from wallfollow.run.train import EpisodeLog, schedule
from wallfollow.task.task import END_LOST_WALL, END_STALL, WallFollowTask

ONE = np.zeros(1, dtype=np.int64)
OnUpdate = Callable[[Learner, int, bool], None]  # (learner, step of the episode from 0, terminal)


class StepwiseGreedy:
    """Greedy in a table, but not a ``GreedyPolicy``: ``rollout`` steps it in Python."""

    def __init__(self, q: NDArray[np.float64]) -> None:
        self.q = q

    def act(self, state: int, rng: np.random.Generator) -> int:
        return greedy_action(self.q[state], rng)


def stepwise_rollout(
    task: WallFollowTask, q: NDArray[np.float64], rng: np.random.Generator, start: Any = None
) -> Rollout:
    return rollout(task, StepwiseGreedy(q), rng, start)


def failure_starts(
    cfg: Config, stage: StageConfig, q: NDArray[np.float64], rng: np.random.Generator
) -> NDArray[np.float64]:
    """``run.replay.failure_starts`` with its probes stepped in Python."""
    task = WallFollowTask(cfg, stage.world, stage.replay_probe_s)
    back = round(stage.replay_before_s / task.state_s)
    poses = []
    for start in task.starts.sample(rng, stage.replay_probes):
        r = stepwise_rollout(task, q, rng, start)
        if r.end in (END_STALL, END_LOST_WALL):
            failed_at = r.actions.size if r.end == END_STALL else round(r.survival_s / task.state_s)
            poses.append(r.poses[max(0, failed_at - back)])
    return np.array(poses, dtype=np.float64).reshape(-1, 3)


@dataclass
class Trained:
    q: NDArray[np.float64]
    visits: NDArray[np.int64]
    rows: list[dict[str, Any]] = field(default_factory=list)
    rng: np.random.Generator = field(default_factory=np.random.default_rng)


def train_stepwise(cfg: Config, on_update: OnUpdate | None = None) -> Trained:
    """Every stage of ``cfg`` in order with one learner, one state at a time."""
    rng = np.random.default_rng(cfg.seed)
    tasks = [WallFollowTask(cfg, st.world, st.max_episode_s) for st in cfg.stages]
    agent = make_learner(cfg.agent, 1, tasks[0].encoder)
    behaviour = EpsilonGreedyBehaviour(1)
    out = Trained(agent.q[0], agent.visits[0], rng=rng)
    replay: tuple[int, NDArray[np.float64]] = (-1, np.zeros((0, 3)))
    for k, episode, eps in schedule(cfg):
        task, stage = tasks[k], cfg.stages[k]
        start = task.starts.sample(rng, 1)[0] if stage.starts != "failure_replay" else None
        if start is None:
            if replay[0] != k:
                replay = (k, failure_starts(cfg, stage, agent.q[0], rng))
            pool = replay[1]
            start = pool[int(rng.integers(len(pool)))] if len(pool) else task.starts.sample(rng, 1)[0]
        s = task.reset(rng, start)
        agent.begin_episode(ONE)
        behaviour.restart(ONE)
        epsilon = np.array([eps])
        a = int(behaviour.act(agent.q, ONE, np.array([s]), epsilon, [rng])[0])
        ret, t = 0.0, 0
        while True:
            step = task.step(a)
            a2 = int(behaviour.act(agent.q, ONE, np.array([step.state]), epsilon, [rng])[0])
            if on_update is not None:
                on_update(agent, t, step.terminated)
            agent.update(
                ONE, np.array([s]), np.array([a]), np.array([step.reward]), np.array([step.state]),
                np.array([a2]), np.array([step.terminated]), epsilon,
            )  # fmt: skip
            ret += step.reward
            s, a, t = step.state, a2, t + 1
            if step.terminated or step.truncated:
                break
        x, y, theta = (float(v) for v in start)
        log = EpisodeLog(stage.name, episode, x, y, theta, task.steps, task.sim_s, ret, task.distance_m,
                         step.end, eps)  # fmt: skip
        out.rows.append(log.row())
    return out
