"""Training: the paper's curriculum of stages, one learner carried through all of them; many learners
(seeds) in lockstep, one robot each, byte-identical to training each alone.

Crash safety: a run is checkpointed at episode boundaries only (``checkpoint.py``), where the traces are
zero and the next episode resets the task, so Q, the visit counts, the run's single Generator and the
episode counter are its whole state. Resuming restores exactly those and continues with the next
episode of the same schedule, so an interrupted run (Ctrl-C, SIGTERM, even SIGKILL) resumed any number
of times writes the same bytes of ``episodes.csv`` and ``q/*.npz`` as an uninterrupted one. Checkpoints
are taken every ``checkpoint_every_s`` of wall time, at every Q snapshot, on a stop request and at the
end; a SIGKILL loses at most the episodes since the last one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent.algorithms import make_learner
from wallfollow.agent.base import Learner
from wallfollow.agent.behaviour import EpsilonGreedyBehaviour
from wallfollow.config import Config
from wallfollow.errors import WallfollowError
from wallfollow.run import _kernels
from wallfollow.run.checkpoint import Checkpoint, Checkpointer
from wallfollow.run.noise import NoiseAhead
from wallfollow.run.replay import failure_starts
from wallfollow.run.rundir import RunDir, load_q, save_npz
from wallfollow.task.encoding import StateEncoder
from wallfollow.task.task import ENDS, WallFollowTasks

MAX_LOCKSTEP_LEARNERS = 10_000  # learners in one lockstep run (train --seeds, a trial's block of seeds)
MAX_LOCKSTEP_Q_BYTES = 256 * 2**20  # their Q tables together (visit counts and traces as much again)
IN_KERNEL_RUN = 32  # episodes at most that end and begin in one call of the compiled loop, per learner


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
    policy_q: NDArray[np.float64] | None = None  # mean of the last policy_snapshots snapshots, if > 1

    @property
    def policy(self) -> NDArray[np.float64]:
        """The greedy policy's table: the averaged snapshots when the config asks for them, else Q."""
        return self.q if self.policy_q is None else self.policy_q

    @property
    def sim_s(self) -> float:
        return sum(e.sim_s for e in self.episodes)


Progress = Callable[[EpisodeLog, int], None]  # (the episode just finished, states so far)
ManyProgress = Callable[[int, EpisodeLog, int], None]  # (learner, its episode just finished, its states)


def check_lockstep(n_learners: int, n_states: int, n_actions: int = 3) -> None:
    """Refuse, before anything is allocated, more learners in lockstep than the limits allow."""
    q_bytes = n_learners * n_states * n_actions * 8
    if n_learners > MAX_LOCKSTEP_LEARNERS or q_bytes > MAX_LOCKSTEP_Q_BYTES:
        raise WallfollowError(
            f"{n_learners:,} learners of {n_states:,} states in lockstep ({q_bytes:,} bytes of Q) exceed "
            f"the limit of {MAX_LOCKSTEP_LEARNERS:,} learners and {MAX_LOCKSTEP_Q_BYTES:,} bytes; "
            "train fewer seeds at once (e.g. --seeds 0-999, then 1000-1999)"
        )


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
    it says so, training checkpoints and returns early (``result.stopped``). This is ``train_many`` with
    one learner.
    """
    one = None if progress is None else (lambda _i, log, states: progress(log, states))
    return train_many([cfg], [run], one, stop, [resume])[0]


def train_many(
    cfgs: Sequence[Config],
    runs: Sequence[RunDir | None] | None = None,
    progress: ManyProgress | None = None,
    stop: Callable[[], bool] | None = None,
    resumes: Sequence[Checkpoint | None] | None = None,
    interim_checkpoints: bool = True,
) -> list[TrainResult]:
    """Train one learner per config in lockstep: configs that differ only in ``seed``, one robot each in
    every stage's world. Learner i draws only from its own Generator and updates only its own table, so
    its run is byte-identical to ``train(cfgs[i])``. Without ``interim_checkpoints`` a run is
    checkpointed only at its start, end or stop (for work that is redone whole when interrupted, such as
    a sweep's trial); its files at the end are the same.

    Each call of the compiled loop (``run/_kernels.learn``) runs every learner of a stage on until its
    episode ends or its next random draw is due; the draw is made here, from the learner's Generator, in
    the order the step-by-step loop makes it. On a stop request every learner finishes its current
    episode, checkpoints and returns.
    """
    cfg = _common(cfgs)
    n = len(cfgs)
    check_lockstep(n, StateEncoder(cfg.encoder).n_states, cfg.actions.n_actions)
    tasks = [WallFollowTasks(cfg, st.world, st.max_episode_s, n) for st in cfg.stages]  # every map first
    agent = make_learner(cfg.agent, n, tasks[0].encoder, tasks[0].n_actions)
    behaviour = EpsilonGreedyBehaviour(n)
    book = _Learners(cfgs, runs, resumes, tasks, agent, behaviour, progress, stop, interim_checkpoints)
    rngs, noise = book.rngs, book.noise
    learner, draws = (agent.rule, agent.tables), (behaviour.uniforms, behaviour.used)
    compiled = [task.kernel_args() for task in tasks]
    mores: dict[int, tuple[Any, ...] | None] = {}  # each stage's, made when it is first trained in
    book.begin(book.unfinished())
    while groups := book.groups():  # (stage, its learners); changes at episode ends
        for k, idx in groups:
            if book.more is not None:  # each learner alone, its draws made in the kernel from its Generator
                if k not in mores:
                    mores[k] = book.stage_more(cfg.stages[k].starts, tasks[k])
                for i in idx.tolist():
                    _kernels.learn(compiled[k], learner, draws, book.episode, None, book.one[i], book.status,
                                   rngs[i], mores[k])  # fmt: skip
                    book.absorb(i, tasks[k])  # the episodes that ended and began in the kernel
                    book.end_episodes(tasks[k], book.one[i], book.status)
                continue
            status = np.empty(idx.size, dtype=np.int64)
            _kernels.learn(compiled[k], learner, draws, book.episode, noise.args, idx, status)
            for i, event in zip(idx.tolist(), status.tolist(), strict=True):
                if event == _kernels.NEED_UNIFORMS:
                    behaviour.refill(i, rngs[i])
                elif event == _kernels.NEED_NOISE:  # rows up to the next refill at most
                    noise.draw(i, rngs[i], behaviour.block - int(behaviour.used[i]) + 1)
            if (status > 0).any():
                book.end_episodes(tasks[k], idx[status > 0], status[status > 0])  # log, snapshot, next
    return book.finish()


class _Learners:
    """The per-learner bookkeeping of ``train_many``: each learner's place in the curriculum, state and
    next action, return so far, episode log, checkpoints, Generator and failure-replay start poses."""

    def __init__(
        self,
        cfgs: Sequence[Config],
        runs: Sequence[RunDir | None] | None,
        resumes: Sequence[Checkpoint | None] | None,
        tasks: list[WallFollowTasks],
        agent: Learner,
        behaviour: EpsilonGreedyBehaviour,
        progress: ManyProgress | None,
        stop: Callable[[], bool] | None,
        interim: bool = True,
    ) -> None:
        n = len(cfgs)
        self.cfg, self.tasks, self.agent, self.behaviour = cfgs[0], tasks, agent, behaviour
        self.progress, self.stop, self.stopping = progress, stop, False
        self.interim = interim  # checkpoints between the start and the end (train_many's interim_checkpoints)
        self.runs = list(runs) if runs is not None else [None] * n
        resumes = list(resumes) if resumes is not None else [None] * n
        self.plan = list(schedule(self.cfg))  # the same curriculum for every learner
        self.rngs = [np.random.default_rng(c.seed) for c in cfgs]
        self.results = [TrainResult(agent.q[i], agent.visits[i]) for i in range(n)]
        self.replay = [(-1, np.zeros((0, 3))) for _ in range(n)]  # (stage, start poses) of failure replay
        self.savers = [Checkpointer(c, r, 0.0 if ck is None else ck.wall_s)
                       for c, r, ck in zip(cfgs, self.runs, resumes, strict=True)]  # fmt: skip
        self.s, self.a = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)  # state, next action
        self.stage = np.full(n, -1, dtype=np.int64)  # -1: not in an episode
        self._groups: list[tuple[int, NDArray[np.int64]]] | None = None  # see groups()
        self.eps, self.ret, self.starts = np.zeros(n), np.zeros(n), np.zeros((n, 3))
        # Where each learner is in the compiled loop; the outcome of a step whose update waits for uniforms.
        self.phase = np.zeros(n, dtype=np.int64)
        steps = (np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n, np.int64))
        self.episode = (
            self.s,
            self.a,
            self.eps,
            self.ret,
            self.phase,
            *steps,
        )  # as the compiled loop takes them
        self.noise = NoiseAhead(n, self.cfg.laser.beams, self.cfg.laser.noise_std_m)
        # Episodes that end and begin in the kernel (noise-free, nothing to ask after each episode): see
        # _in_kernel; ``more`` = what the kernel reads and writes for them (run/_kernels.learn).
        self.more: tuple[Any, ...] | None = None
        self.runs_ahead = np.zeros(len(self.plan), dtype=np.int64)  # a stop to ask: every episode ends here
        if stop is None:
            self.runs_ahead = np.minimum(_in_kernel(self.cfg, self.plan), IN_KERNEL_RUN)
        if self.noise.args is None:
            epsilons = np.array([eps for _, _, eps in self.plan] + [0.0])
            log = np.zeros((n, max(1, int(self.runs_ahead.max(initial=0))), 7))
            self.more = (epsilons, np.zeros(n, np.int64), np.zeros(n, np.int64), self.starts, log,
                         np.zeros(n, np.int64))  # fmt: skip
        self.one = [np.array([i], dtype=np.int64) for i in range(n)]
        self.status = np.zeros(1, dtype=np.int64)
        for i, ck in enumerate(resumes):
            if ck is not None:
                _restore(ck, agent, i, self.rngs[i], self.results[i])
                self.replay[i] = (ck.replay_stage, ck.replay_starts)
            else:  # a run directory always has a checkpoint
                self.savers[i].save(agent.q[i], agent.visits[i], self.rngs[i], [], 0)

    def stage_more(self, starts: str, task: WallFollowTasks) -> tuple[Any, ...] | None:
        """``more`` of the compiled loop in ``task``'s stage (its ``starts``): the learners' (``self.more``)
        and the stage's start poses, which the kernel draws from as ``StartSampler.sample`` does (None: no
        episode begins in the kernel). A failure-replay stage begins none there (``_in_kernel``)."""
        if self.more is None:
            return None
        if starts == "failure_replay":
            return (*self.more, np.zeros((0, 3)))
        candidates = np.ascontiguousarray(task.starts.candidates, dtype=np.float64)
        if candidates.shape[0] > 2**32:  # beyond the kernel's 32-bit draw: every episode begins here
            raise WallfollowError(f"{candidates.shape[0]} start poses: more than the 2**32 a stage may have")
        return (*self.more, candidates)

    def absorb(self, i: int, task: WallFollowTasks) -> None:
        """Log the episodes of learner i that ended in the kernel (the next one begun there each time)."""
        assert self.more is not None
        log, logged = self.more[4], self.more[5]
        for x, y, theta, steps, ret, distance_m, end in log[i, : logged[i]].tolist():
            entry = self._append(i, task, (x, y, theta), int(steps), ret, distance_m, int(end))
            if self.progress is not None:
                self.progress(i, entry, self.results[i].states)
        logged[i] = 0

    def _append(
        self, i: int, task: WallFollowTasks, start: tuple[float, float, float], steps: int, ret: float,
        distance_m: float, end: int,
    ) -> EpisodeLog:  # fmt: skip
        """Learner i's next episode of the curriculum, ended with ``end``, added to its log and counts."""
        r = self.results[i]
        k, episode, epsilon = self.plan[len(r.episodes)]
        log = EpisodeLog(self.cfg.stages[k].name, episode, *start, steps, steps * task.state_s, ret,
                         distance_m, ENDS[end], epsilon)  # fmt: skip
        r.episodes.append(log)
        r.states += steps
        return log

    def unfinished(self) -> list[int]:
        return [i for i, r in enumerate(self.results) if len(r.episodes) < len(self.plan)]

    def groups(self) -> list[tuple[int, NDArray[np.int64]]]:
        """(stage, learner indices) of every stage that has learners in an episode; kept until an episode
        ends or begins (most calls of the compiled loop return for a refill of uniforms)."""
        if self._groups is None:
            stages = np.unique(self.stage[self.stage >= 0]).tolist()
            self._groups = [(k, np.flatnonzero(self.stage == k)) for k in stages]
        return self._groups

    def begin(self, learners: list[int]) -> None:
        """Start each learner's next episode, the learners of each stage together."""
        self._groups = None
        for i in learners:
            self.stage[i], _, self.eps[i] = self.plan[len(self.results[i].episodes)]
        for k, task in enumerate(self.tasks):
            idx = np.array([i for i in learners if self.stage[i] == k], dtype=np.int64)
            if idx.size:
                if self.more is not None:  # where each is in the curriculum, how many may begin in the kernel
                    p = np.array([len(self.results[i].episodes) for i in idx.tolist()], dtype=np.int64)
                    self.more[1][idx], self.more[2][idx] = p, self.runs_ahead[p]
                self.starts[idx] = [self.start_pose(i, k, task) for i in idx.tolist()]
                self.s[idx] = task.reset(idx, self.rngs, self.starts[idx])
                self.agent.begin_episode(idx)  # traces <- 0
                self.behaviour.restart(idx)  # the first action draws a fresh block of uniforms
                self.phase[idx] = _kernels.FIRST
                self.ret[idx] = 0.0

    def start_pose(self, i: int, k: int, task: WallFollowTasks) -> NDArray[np.float64]:
        stage = self.cfg.stages[k]
        if stage.starts == "failure_replay":
            if self.replay[i][0] != k:  # entering the stage: probe the greedy policy for its failures
                self.replay[i] = (k, failure_starts(self.cfg, stage, self.agent.q[i], self.rngs[i], task))
            pool = self.replay[i][1]
            if len(pool):
                pose: NDArray[np.float64] = pool[int(self.rngs[i].integers(len(pool)))]
                return pose
        sampled: NDArray[np.float64] = task.starts.sample(self.rngs[i], 1)[0]
        return sampled

    def end_episodes(self, task: WallFollowTasks, idx: NDArray[np.int64], ends: NDArray[np.int64]) -> None:
        """Log the episodes of learners ``idx`` that ended with ``ends``, snapshot and checkpoint, and begin
        the learners' next ones."""
        more = []
        self._groups = None
        for i, end in zip(idx.tolist(), ends.tolist(), strict=True):
            self.noise.settle(i, self.rngs[i])  # before any other draw, and before a checkpoint
            self.stage[i] = -1
            if self._finish(i, task, end):
                more.append(i)
        self.begin(more)

    def _finish(self, i: int, task: WallFollowTasks, end: int) -> bool:
        r, cfg = self.results[i], self.cfg
        x, y, theta = self.starts[i].tolist()
        log = self._append(i, task, (x, y, theta), int(task.steps[i]), float(self.ret[i]),
                           float(task.distance_m[i]), end)  # fmt: skip
        episode = log.episode
        snapshot = is_snapshot(cfg, episode, len(self.plan))
        if snapshot:
            _snapshot(r, self.agent, i, episode, self.runs[i])
        if episode == len(self.plan) and cfg.policy_snapshot_count > 1:  # before the last checkpoint
            r.policy_q = _average_policy(r, self.runs[i], cfg, episode, self.agent.visits[i])
        if self.progress is not None:
            self.progress(i, log, r.states)
        asked = self.stopping or (self.stop is not None and self.stop())
        r.stopped = asked and episode < len(self.plan)
        self.stopping = self.stopping or r.stopped
        last = episode == len(self.plan)
        due = r.stopped or last or (self.interim and (snapshot or self.savers[i].due()))
        if due and self.runs[i] is not None:  # without a run directory there is nothing to write
            rows = [e.row() for e in r.episodes]
            self.savers[i].save(
                self.agent.q[i], self.agent.visits[i], self.rngs[i], rows, r.states, self.replay[i]
            )
        return not r.stopped and episode < len(self.plan)

    def finish(self) -> list[TrainResult]:
        for i, r in enumerate(self.results):
            if not self.plan:
                _snapshot(r, self.agent, i, 0, self.runs[i])
            r.wall_s = self.savers[i].wall_s()
        return self.results


def _in_kernel(cfg: Config, plan: list[tuple[int, int, float]]) -> NDArray[np.int64]:
    """For each episode of the curriculum (by index), how many of the episodes after it may begin in the
    compiled loop, one after another: those after an episode that needs nothing of Python at its end (no
    Q snapshot, not the last of its stage or of the run) and that start from the start sampler (failure
    replay probes the policy first). A checkpoint then waits for the next episode that ends in Python."""
    total = len(plan)
    ahead = np.zeros(total, dtype=np.int64)
    for p in range(total - 2, -1, -1):
        k, episode, _ = plan[p]
        same = plan[p + 1][0] == k and cfg.stages[k].starts != "failure_replay"
        if same and not is_snapshot(cfg, episode, total):
            ahead[p] = ahead[p + 1] + 1
    return ahead


def _common(cfgs: Sequence[Config]) -> Config:
    """The config all learners share; they may differ only in their seeds."""
    if not cfgs:
        raise WallfollowError("train_many needs at least one config")
    base = dataclasses.replace(cfgs[0], seed=0)
    for c in cfgs[1:]:
        if dataclasses.replace(c, seed=0) != base:
            raise WallfollowError("learners trained together must share their config except for the seed")
    return cfgs[0]


def _restore(ck: Checkpoint, agent: Learner, i: int, rng: np.random.Generator, result: TrainResult) -> None:
    agent.q[i] = ck.q
    agent.visits[i] = ck.visits
    rng.bit_generator.state = ck.rng_state
    result.episodes = [EpisodeLog.from_row(r) for r in ck.rows()]
    result.states = ck.states


def is_snapshot(cfg: Config, episode: int, total: int) -> bool:
    """Whether Q is snapshot after ``episode`` of ``total``: every ``snapshot_every`` and the last."""
    return episode % cfg.snapshot_every == 0 or episode == total


def snapshot_episodes(cfg: Config, total: int) -> list[int]:
    """The episodes after which Q is snapshot (:func:`is_snapshot`)."""
    return [e for e in range(1, total + 1) if is_snapshot(cfg, e, total)]


def _average_policy(
    result: TrainResult, run: RunDir | None, cfg: Config, total: int, visits: NDArray[np.int64]
) -> NDArray[np.float64]:
    """The mean of the last ``policy_snapshots`` Q snapshots (read back from the run for those an earlier,
    resumed process took), written to ``q/policy.npz`` before the run's last checkpoint, so a run that
    resumes as finished has it: averaging the iterates of a constant step size steadies the greedy policy
    in states whose actions are nearly tied."""
    chosen = snapshot_episodes(cfg, total)[-cfg.policy_snapshot_count :]
    tables = [result.snapshots[e] if e in result.snapshots or run is None else load_q(run.q_path(e))[0]
              for e in chosen]  # fmt: skip
    policy: NDArray[np.float64] = np.mean(tables, axis=0)
    if run is not None:
        save_npz(run.policy_path, q=policy, visits=visits, episode=np.array(total))
    return policy


def _snapshot(result: TrainResult, agent: Learner, i: int, episode: int, run: RunDir | None) -> None:
    result.snapshots[episode] = agent.q[i].copy()
    if run is not None:
        run.write_q(episode, agent.q[i], agent.visits[i])
