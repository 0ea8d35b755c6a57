"""Training: the paper's curriculum of stages, one Sarsa(lambda) learner carried through all of them."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent.sarsa import SarsaLambda
from wallfollow.config import Config
from wallfollow.rundir import RunDir
from wallfollow.task import WallFollowTask


@dataclass(frozen=True)
class EpisodeLog:
    """One row of ``episodes.csv``."""

    stage: str
    episode: int  # counted across stages, from 1
    start_x_m: float
    start_y_m: float
    start_theta_rad: float
    steps: int
    sim_s: float
    ret: float
    distance_m: float
    end: str
    epsilon: float

    def row(self) -> dict[str, Any]:
        return {
            "stage": self.stage, "episode": self.episode, "start_x_m": self.start_x_m,
            "start_y_m": self.start_y_m, "start_theta_rad": self.start_theta_rad, "steps": self.steps,
            "sim_s": self.sim_s, "return": self.ret, "distance_m": self.distance_m, "end": self.end,
            "epsilon": self.epsilon,
        }  # fmt: skip


@dataclass
class TrainResult:
    """What a training run produced."""

    q: NDArray[np.float64]
    visits: NDArray[np.int64]
    episodes: list[EpisodeLog] = field(default_factory=list)
    states: int = 0
    wall_s: float = 0.0
    snapshots: dict[int, NDArray[np.float64]] = field(default_factory=dict)

    @property
    def sim_s(self) -> float:
        return sum(e.sim_s for e in self.episodes)


Progress = Callable[[EpisodeLog, int], None]  # (the episode just finished, states so far)


def run_episode(
    task: WallFollowTask,
    agent: SarsaLambda,
    epsilon: float,
    rng: np.random.Generator,
    stage: str,
    episode: int,
) -> EpisodeLog:
    """One episode of Sarsa(lambda) from a sampled start pose."""
    s = task.reset(rng)
    start = task.pose
    agent.begin_episode()  # traces <- 0
    policy = agent.policy(epsilon)
    a = policy.act(s, rng)
    ret = 0.0
    while True:
        step = task.step(a)
        a2 = policy.act(step.state, rng)
        agent.update(s, a, step.reward, step.state, a2, terminal=step.terminated)
        ret += step.reward
        if step.terminated or step.truncated:
            break
        s, a = step.state, a2  # easy to overlook
    return EpisodeLog(
        stage, episode, float(start[0]), float(start[1]), float(start[2]), task.steps, task.sim_s, ret,
        task.distance_m, step.end, epsilon,
    )  # fmt: skip


def make_agent(cfg: Config, n_states: int) -> SarsaLambda:
    a = cfg.agent
    return SarsaLambda(n_states, 3, a.alpha, a.gamma, a.lam, a.trace)


def train(cfg: Config, run: RunDir | None = None, progress: Progress | None = None) -> TrainResult:
    """Run every stage of ``cfg`` in order, Q carried over; snapshot Q every ``snapshot_every`` episodes."""
    rng = np.random.default_rng(cfg.seed)
    tasks = [WallFollowTask(cfg, st.world, st.max_episode_s) for st in cfg.stages]  # load every map first
    agent = make_agent(cfg, tasks[0].encoder.n_states)
    result = TrainResult(agent.q, agent.visits)
    t0 = time.perf_counter()
    episode = 0
    for stage, task in zip(cfg.stages, tasks, strict=True):
        epsilon = stage.epsilon
        for _ in range(stage.episodes):
            episode += 1
            log = run_episode(task, agent, epsilon, rng, stage.name, episode)
            epsilon *= cfg.agent.epsilon_decay
            result.episodes.append(log)
            result.states += log.steps
            if episode % cfg.snapshot_every == 0:
                _snapshot(result, agent, episode, run)
            if progress is not None:
                progress(log, result.states)
    if episode not in result.snapshots:
        _snapshot(result, agent, episode, run)
    result.wall_s = time.perf_counter() - t0
    return result


def _snapshot(result: TrainResult, agent: SarsaLambda, episode: int, run: RunDir | None) -> None:
    result.snapshots[episode] = agent.q.copy()
    if run is not None:
        run.write_q(episode, agent.q, agent.visits)
        run.write_episodes(e.row() for e in result.episodes)
