"""Training: the paper's curriculum of stages, one Sarsa(lambda) learner carried through all of them.

Crash safety: a run is checkpointed at episode boundaries only (``checkpoint.py``), where the traces are
zero and the next episode resets the task, so Q, the visit counts, the run's single Generator and the
episode counter are its whole state. Resuming restores exactly those and continues with the next
episode of the same schedule, so an interrupted run (Ctrl-C, SIGTERM, even SIGKILL) resumed any number
of times writes the same bytes of ``episodes.csv`` and ``q/*.npz`` as an uninterrupted one. Checkpoints
are taken every ``checkpoint_every_s`` of wall time, at every Q snapshot, on a stop request and at the
end; a SIGKILL loses at most the episodes since the last one.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent.sarsa import SarsaLambda
from wallfollow.checkpoint import Checkpoint, Checkpointer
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

    @classmethod
    def from_row(cls, r: dict[str, str]) -> EpisodeLog:
        """The inverse of ``row`` for a row read back from ``episodes.csv`` (floats round-trip exactly)."""
        f = float
        return cls(
            r["stage"], int(r["episode"]), f(r["start_x_m"]), f(r["start_y_m"]), f(r["start_theta_rad"]),
            int(r["steps"]), f(r["sim_s"]), f(r["return"]), f(r["distance_m"]), r["end"], f(r["epsilon"]),
        )  # fmt: skip


@dataclass
class TrainResult:
    """What a training run produced."""

    q: NDArray[np.float64]
    visits: NDArray[np.int64]
    episodes: list[EpisodeLog] = field(default_factory=list)
    states: int = 0
    wall_s: float = 0.0
    snapshots: dict[int, NDArray[np.float64]] = field(default_factory=dict)  # taken by this process
    stopped: bool = False  # a stop request ended it early, after a checkpoint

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


def schedule(cfg: Config) -> Iterator[tuple[int, int, float]]:
    """(stage index, episode number counted from 1, epsilon) of every episode of the curriculum."""
    episode = 0
    for i, stage in enumerate(cfg.stages):
        epsilon = stage.epsilon  # each stage starts at its own epsilon
        for _ in range(stage.episodes):
            episode += 1
            yield i, episode, epsilon
            epsilon *= cfg.agent.epsilon_decay


def train(
    cfg: Config,
    run: RunDir | None = None,
    progress: Progress | None = None,
    stop: Callable[[], bool] | None = None,
    resume: Checkpoint | None = None,
) -> TrainResult:
    """Run every stage of ``cfg`` in order, Q carried over; snapshot Q every ``snapshot_every`` episodes.

    ``resume`` continues from a checkpoint of this config; ``stop`` is asked after every episode and, when
    it says so, training checkpoints and returns early (``result.stopped``).
    """
    rng = np.random.default_rng(cfg.seed)
    tasks = [WallFollowTask(cfg, st.world, st.max_episode_s) for st in cfg.stages]  # load every map first
    agent = make_agent(cfg, tasks[0].encoder.n_states)
    result = TrainResult(agent.q, agent.visits)
    saver = Checkpointer(cfg, run, 0.0 if resume is None else resume.wall_s)
    if resume is not None:
        _restore(resume, agent, rng, result)
    else:
        saver.save(agent.q, agent.visits, rng, [], 0)  # a run directory always has a checkpoint
    total = sum(st.episodes for st in cfg.stages)
    for i, episode, epsilon in itertools.islice(schedule(cfg), len(result.episodes), None):
        log = run_episode(tasks[i], agent, epsilon, rng, cfg.stages[i].name, episode)
        result.episodes.append(log)
        result.states += log.steps
        snapshot = episode % cfg.snapshot_every == 0 or episode == total
        if snapshot:
            _snapshot(result, agent, episode, run)
        if progress is not None:
            progress(log, result.states)
        result.stopped = stop is not None and stop() and episode < total
        if snapshot or result.stopped or saver.due():
            saver.save(agent.q, agent.visits, rng, [e.row() for e in result.episodes], result.states)
        if result.stopped:
            break
    if total == 0:
        _snapshot(result, agent, 0, run)
    result.wall_s = saver.wall_s()
    return result


def _restore(ck: Checkpoint, agent: SarsaLambda, rng: np.random.Generator, result: TrainResult) -> None:
    agent.q[...] = ck.q
    agent.visits[...] = ck.visits
    rng.bit_generator.state = ck.rng_state
    result.episodes = [EpisodeLog.from_row(r) for r in ck.rows()]
    result.states = ck.states


def _snapshot(result: TrainResult, agent: SarsaLambda, episode: int, run: RunDir | None) -> None:
    result.snapshots[episode] = agent.q.copy()
    if run is not None:
        run.write_q(episode, agent.q, agent.visits)
