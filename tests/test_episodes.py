"""The compiled episodes (``run/_kernels``) against the step-by-step loops of ``tests/naive_train.py``: the
same bytes for every algorithm and trace kind, with and without laser noise, with failure replay, in
lockstep and alone; greedy rollouts with tie-breaks; and the noise drawn ahead equals the noise drawn
scan by scan."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests import naive_train
from wallfollow.agent.base import Learner
from wallfollow.agent.policy import GreedyPolicy
from wallfollow.config import ALGORITHMS, TRACE_KINDS, Config, StageConfig
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.run import _kernels as run_kernels
from wallfollow.run.evaluate import evaluate_many, evaluate_policy, evaluation_starts, greedy_rollouts
from wallfollow.run.noise import NoiseAhead
from wallfollow.run.replay import failure_starts
from wallfollow.run.train import IN_KERNEL_RUN, _in_kernel, schedule, train, train_many
from wallfollow.task.task import WallFollowTask, WallFollowTasks

SHORT = ["stages.0.episodes=6", "stages.1.episodes=1", "stages.1.max_episode_s=15", "agent.gamma=0.9"]
VARIANTS = [("sarsa_lambda", t) for t in TRACE_KINDS] + [("watkins_q", t) for t in TRACE_KINDS]
VARIANTS += [(name, "replacing") for name in ALGORITHMS if name not in ("sarsa_lambda", "watkins_q")]


def _cfg(*extra: str) -> Config:
    return apply_overrides(load_config("paper"), [*SHORT, *extra])


def _same(cfg: Config) -> None:
    compiled = train(cfg)
    stepwise = naive_train.train_stepwise(cfg)
    assert [e.row() for e in compiled.episodes] == stepwise.rows
    assert compiled.q.tobytes() == stepwise.q.tobytes()
    assert compiled.visits.tobytes() == stepwise.visits.tobytes()


@pytest.mark.parametrize(("algorithm", "trace"), VARIANTS)
def test_compiled_training_equals_the_stepwise_loop(algorithm: str, trace: str) -> None:
    """Episode log, Q and visits to the byte, on a curriculum of two worlds (one greedy stage)."""
    _same(_cfg(f"agent.algorithm={algorithm}", f"agent.trace={trace}", "agent.lam=0.8"))


@pytest.mark.parametrize("algorithm", ["sarsa_lambda", "expected_sarsa"])
def test_compiled_training_with_laser_noise_equals_the_stepwise_loop(algorithm: str) -> None:
    """Noise drawn ahead in chunks and settled at every episode end: the same draws as scan by scan.
    Long episodes (a 60 s cap, high epsilon) cross several blocks of uniforms and chunks of noise."""
    _same(_cfg("laser.noise_std_m=0.05", f"agent.algorithm={algorithm}", "stages.0.epsilon=0.5", "seed=3"))


def test_compiled_training_with_failure_replay_equals_the_stepwise_loop() -> None:
    cfg = _cfg()
    replay = StageConfig("replay", "small_room", 4, 0.1, 10.0, "failure_replay", 4, 30.0, 2.0)
    _same(dataclasses.replace(cfg, stages=(*cfg.stages, replay)))


def test_traces_zero_at_each_episode_start_and_terminal_flag() -> None:
    """In the loop the compiled one must equal: every episode's first update finds all traces 0, and its
    last update is terminal exactly for a stall or a lost wall (a time cap bootstraps)."""
    cfg = _cfg("stages.0.max_episode_s=3", "stages.1.episodes=0")
    first: list[bool] = []
    last: list[bool] = []

    def on_update(agent: Learner, t: int, terminal: bool) -> None:
        if t == 0:
            first.append(bool(agent.traces.any()))
            last.append(False)
        last[-1] = terminal

    stepwise = naive_train.train_stepwise(cfg, on_update)
    assert first == [False] * 6
    assert last == [row["end"] != "time" for row in stepwise.rows]
    assert {row["end"] for row in stepwise.rows} >= {"time"}  # both kinds occur
    assert train(cfg).q.tobytes() == stepwise.q.tobytes()


def test_lockstep_learners_equal_the_stepwise_loop_each() -> None:
    """Three seeds in one compiled loop, their episodes ending at different states."""
    cfgs = [_cfg("laser.noise_std_m=0.02", f"seed={seed}") for seed in range(3)]
    for cfg, result in zip(cfgs, train_many(cfgs), strict=True):
        stepwise = naive_train.train_stepwise(cfg)
        assert [e.row() for e in result.episodes] == stepwise.rows
        assert result.q.tobytes() == stepwise.q.tobytes()


def test_episodes_begun_in_the_kernel_equal_the_stepwise_loop_alone_and_in_lockstep() -> None:
    """Noise-free, no stop to ask: runs of episodes end and begin inside one call (more than
    ``IN_KERNEL_RUN`` in a row between snapshots, so a run is also cut by the cap), in lockstep too."""
    cfgs = [_cfg("stages.0.episodes=40", "snapshot_every=1000", f"seed={seed}") for seed in range(3)]
    assert _in_kernel(cfgs[0], list(schedule(cfgs[0])))[0] == 39 > IN_KERNEL_RUN
    for cfg, result in zip(cfgs, train_many(cfgs), strict=True):
        stepwise = naive_train.train_stepwise(cfg)
        assert [e.row() for e in result.episodes] == stepwise.rows
        assert result.q.tobytes() == stepwise.q.tobytes()
        asked = train(cfg, stop=lambda: False)  # a stop to ask: every episode ends in Python
        assert asked.episodes == result.episodes and asked.q.tobytes() == result.q.tobytes()


@pytest.mark.parametrize("k", [1, 2, 3, 7, 100, 12_345, 2**31 + 5, 2**32])
def test_the_kernel_draws_a_start_index_as_numpy_integers_does(k: int) -> None:
    """An episode begun in the kernel draws its start as ``StartSampler.sample`` does, with numpy's
    ``Generator.integers(0, k)``: the same index and the same Generator state after it, also when the bit
    generator holds half of a 64-bit draw from an earlier 32-bit one (odd seeds)."""
    for seed in range(60):
        ours, numpys = np.random.default_rng(seed), np.random.default_rng(seed)
        for rng in (ours, numpys):
            rng.random()
            if seed % 2:
                rng.integers(0, 5, size=1)  # leaves the upper half-word buffered
        theirs = [int(numpys.integers(0, k, size=1)[0]) for _ in range(4)]
        assert [int(run_kernels._start_index(ours, k)) for _ in range(4)] == theirs
        assert ours.random() == numpys.random()  # the state moved on alike


def test_episodes_end_in_python_where_a_snapshot_a_stage_or_failure_replay_needs_it() -> None:
    cfg = _cfg("snapshot_every=3")  # 6 + 1 episodes: snapshots after 3 and 6 (the stage's last) and 7
    replay = StageConfig("replay", "small_room", 3, 0.1, 10.0, "failure_replay", 4, 30.0, 2.0)
    cfg = dataclasses.replace(cfg, snapshot_every=3, stages=(*cfg.stages, replay))
    plan = list(schedule(cfg))
    assert _in_kernel(cfg, plan).tolist() == [2, 1, 0, 2, 1, 0, 0, 0, 0, 0]


# --- greedy rollouts ----------------------------------------------------------------------------------------


def _tables(rng: np.random.Generator, m: int) -> np.ndarray:
    """Q tables with many tied entries, so that rollouts draw tie-breaks."""
    return rng.choice([0.0, 0.0, 1.0, -1.0], size=(m, 81, 3))


@pytest.mark.parametrize("noise", [0.0, 0.03])
def test_greedy_rollouts_equal_stepwise_rollouts(noise: float) -> None:
    """Five robots on three tables, each with its own generator: trajectories, rewards, ends, distance and
    the generators' final states equal one stepwise rollout at a time."""
    cfg = apply_overrides(load_config("paper"), [f"laser.noise_std_m={noise}"])
    rng = np.random.default_rng(11)
    qs = _tables(rng, 3)
    table_of = np.array([0, 1, 2, 0, 1], dtype=np.int64)
    tasks = WallFollowTasks(cfg, "small_room", 40.0, 5)
    starts = tasks.starts.sample(rng, 5)
    fast_rngs = [np.random.default_rng([4, i]) for i in range(5)]
    fast = greedy_rollouts(tasks, qs, table_of, fast_rngs, starts)
    task = WallFollowTask(cfg, "small_room", 40.0)
    for i, r in enumerate(fast):
        slow_rng = np.random.default_rng([4, i])
        slow = naive_train.stepwise_rollout(task, qs[table_of[i]], slow_rng, starts[i])
        for name in ("poses", "states", "actions", "rewards", "reward_region_good", "reward_region_high"):
            assert getattr(r, name).tobytes() == getattr(slow, name).tobytes(), (i, name)
        assert (r.end, r.sim_s, r.distance_m) == (slow.end, slow.sim_s, slow.distance_m)
        assert fast_rngs[i].bit_generator.state == slow_rng.bit_generator.state
    assert len({r.actions.size for r in fast}) > 1


def test_evaluate_many_equals_evaluate_policy_of_each_table_stepwise() -> None:
    cfg = load_config("robust")
    qs = _tables(np.random.default_rng(2), 3)
    many = evaluate_many(cfg, qs, "small_room", 4, 30.0, seed=5)
    task = WallFollowTask(cfg, "small_room", 30.0)
    starts = evaluation_starts(task, 4, 5)
    for q, rollouts in zip(qs, many, strict=True):
        assert len(rollouts) == 4
        for i, (start, r) in enumerate(zip(starts, rollouts, strict=True)):
            slow = naive_train.stepwise_rollout(task, q, np.random.default_rng([5 + 1_000_003, i]), start)
            assert r.poses.tobytes() == slow.poses.tobytes() and r.end == slow.end
        single = evaluate_policy(cfg, GreedyPolicy(q), "small_room", 4, 30.0, seed=5)
        assert [r.poses.tobytes() for r in single] == [r.poses.tobytes() for r in rollouts]


def test_failure_starts_equal_the_stepwise_probes() -> None:
    """One generator for all probes: the compiled probes run one after another and draw in order."""
    cfg = load_config("paper")
    stage = StageConfig("replay", "small_room", 4, 0.1, 10.0, "failure_replay", 6, 60.0, 2.0)
    q = _tables(np.random.default_rng(8), 1)[0]
    fast_rng, slow_rng = np.random.default_rng(5), np.random.default_rng(5)
    fast = failure_starts(cfg, stage, q, fast_rng)
    assert fast.tobytes() == naive_train.failure_starts(cfg, stage, q, slow_rng).tobytes()
    assert fast_rng.bit_generator.state == slow_rng.bit_generator.state and len(fast) >= 2


# --- noise drawn ahead ------------------------------------------------------------------------------------


def test_noise_drawn_ahead_and_settled_equals_noise_drawn_row_by_row() -> None:
    """A chunk of k rows is k draws of one row; settling after using j rows leaves the generator where
    j draws of one row leave it."""
    a, b = np.random.default_rng(1), np.random.default_rng(1)
    noise = NoiseAhead(1, 7, 0.5, rows=5)
    noise.draw(0, a)
    rows = [b.normal(0.0, 0.5, 7) for _ in range(5)]
    assert noise.buffer[0].tobytes() == np.array(rows).tobytes()
    noise.draw(0, a)
    noise.used[0] = 2
    noise.settle(0, a)
    b.normal(0.0, 0.5, 7)
    b.normal(0.0, 0.5, 7)
    assert a.random() == b.random()
    assert NoiseAhead(3, 7, 0.0).buffer.shape == (3, 0, 0)
