"""Hysteresis on the sonar region (``encoder.sonar_clear_m``): the simulator's memoryless BETWEEN class
against its full readings, the task's rules keeping the bit by hand-computed states, whole rollouts
(compiled and stepwise, and the Gymnasium env) against a Schmitt trigger on the transducers' readings, an
episode's start inheriting nothing, compiled training equal to the stepwise loop, and the default (no key)
unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from tests import naive_train
from tests.conftest import random_grid
from wallfollow.app.env import WallFollowEnv
from wallfollow.config import Config
from wallfollow.config_io import apply_overrides, load_config, to_toml
from wallfollow.errors import WallfollowError
from wallfollow.run.evaluate import greedy_rollouts
from wallfollow.run.train import train
from wallfollow.sim.laser import RangeRegions
from wallfollow.sim.sonar import BETWEEN, CLEAR, NEAR, SonarRegion
from wallfollow.sim.world import World
from wallfollow.task import _kernels as task_kernels
from wallfollow.task.encoding import GOOD, StateEncoder
from wallfollow.task.task import WallFollowTask, WallFollowTasks

PAPER_REGIONS = RangeRegions((-45.0, -15.0, 15.0, 75.0, 135.0), 0.5, 1.0)
NEAR_M, CLEAR_M = 0.4, 0.6  # [m]


def _sonar(*extra: str) -> Config:
    """robust with the generalist's sonar region (transducers 6 and 7, NEAR below 0.4 m), no hysteresis."""
    return apply_overrides(load_config("robust"), ["encoder.sonar=[6, 7]", *extra])


def schmitt(readings_m: np.ndarray, near_m: float, clear_m: float | None) -> np.ndarray:
    """The oracle: the bit (T,) of readings (T, K) along one episode, NEAR below near_m, CLEAR above
    clear_m, else the last step's bit; the first step (an episode's start) by the plain threshold."""
    bits = np.zeros(readings_m.shape[0], dtype=np.int64)
    for t, smallest in enumerate(readings_m.min(axis=1)):
        if smallest < near_m:
            bits[t] = 1
        elif clear_m is None or smallest > clear_m or t == 0:
            bits[t] = 0
        else:
            bits[t] = bits[t - 1]
    return bits


def test_the_key_is_checked_and_left_out_by_default() -> None:
    plain = _sonar()
    assert plain.encoder.sonar_clear_m is None and "sonar_clear_m" not in to_toml(plain)
    assert load_config("generalist").encoder.sonar_clear_m == 0.5  # what the generalist ships with (M6)
    assert StateEncoder(plain.encoder).held_column == -1
    assert _sonar("encoder.sonar_clear_m=0.6").encoder.sonar_clear_m == CLEAR_M
    for bad in ("0.4", "0.3", "5.5"):
        with pytest.raises(WallfollowError, match=r"encoder\.sonar_clear_m.*above encoder\.sonar_near_m"):
            _sonar(f"encoder.sonar_clear_m={bad}")
    with pytest.raises(WallfollowError, match=r"encoder\.sonar_clear_m.*set encoder\.sonar too"):
        apply_overrides(load_config("robust"), ["encoder.sonar_clear_m=0.6"])
    with pytest.raises(WallfollowError, match="clear_m"):
        SonarRegion((6,), NEAR_M, clear_m=NEAR_M)


def test_fast_class_reads_between_as_the_full_readings_do_and_near_as_without_hysteresis() -> None:
    rng = np.random.default_rng(21)
    seen = np.zeros(3, dtype=np.int64)
    for _ in range(15):
        grid = random_grid(rng, 60, 50, float(rng.uniform(0.01, 0.05)))
        transducers = tuple(int(t) for t in rng.choice(16, 3, replace=False))
        near_m = float(rng.uniform(0.15, 1.0))
        held = SonarRegion(transducers, near_m, clear_m=near_m + float(rng.uniform(0.05, 0.5)))
        plain_world, held_world = World(grid, n_robots=200), World(grid, n_robots=200, sonar=held)
        bare_world = World(grid, n_robots=200, sonar=SonarRegion(transducers, near_m))
        xmin, ymin, xmax, ymax = grid.bounds_m
        poses = np.stack(
            [rng.uniform(xmin, xmax, 200), rng.uniform(ymin, ymax, 200), rng.uniform(-4, 4, 200)], 1
        )
        for w in (plain_world, held_world, bare_world):
            w.set_poses(poses)
        classes, bare = held_world.classify(PAPER_REGIONS), bare_world.classify(PAPER_REGIONS)
        assert np.array_equal(classes[:, -1], held.classify_readings(held_world.sonar_scan()))
        assert np.array_equal(classes[:, :-1], plain_world.classify(PAPER_REGIONS))
        assert np.array_equal(classes[:, -1] == NEAR, bare[:, -1] == NEAR)  # the near threshold unchanged
        assert not (bare[:, -1] == BETWEEN).any()  # without clear_m: near or clear, as before
        seen += np.bincount(classes[:, -1], minlength=3)
    assert (seen > 100).all()  # clear, near and between all occur


def test_the_rules_keep_the_bit_between_the_thresholds_and_a_start_inherits_nothing() -> None:
    tasks = WallFollowTasks(_sonar("encoder.sonar_clear_m=0.6"), "small_room", 60.0, 1)
    poses, rules, tracks = tasks.kernel_args()[4], tasks.kernel_args()[11], tasks.kernel_args()[12]
    laser = [GOOD, GOOD, GOOD, GOOD]  # R1..R4, digits of weight 1, 3, 9, 27: laser state 40
    one = np.zeros(1, dtype=np.int64)

    def classes(sonar: int) -> np.ndarray:
        return np.array([[*laser, sonar]], dtype=np.int8)

    def step(sonar: int) -> int:
        out = (np.empty(1, dtype=np.int64), np.empty(1), np.empty(1, dtype=np.int8))
        task_kernels.task_rules(one, one, classes(sonar), np.zeros(1, np.bool_), poses, rules, tracks, *out)
        return int(out[0][0])

    task_kernels.begin_tracks(one, classes(BETWEEN), poses, rules, tracks)
    assert tasks.states[0] == 40  # a start between the thresholds: clear
    assert [step(s) for s in (BETWEEN, NEAR, BETWEEN, BETWEEN, CLEAR, BETWEEN, NEAR)] == [
        40, 121, 121, 121, 40, 40, 121
    ]  # fmt: skip
    task_kernels.begin_tracks(one, classes(BETWEEN), poses, rules, tracks)
    assert tasks.states[0] == 40  # the last episode ended near: the new one does not inherit it
    with pytest.raises(ValueError, match="last state"):
        tasks.encoder.encode(classes(BETWEEN))


@pytest.mark.parametrize("clear_m", [None, CLEAR_M])
def test_rollouts_follow_a_schmitt_trigger_on_the_readings(clear_m: float | None) -> None:
    """Compiled greedy rollouts, the stepwise Python loop and the oracle on the recorded poses agree; with
    clear_m the bit differs from the plain threshold's on some steps, without it never."""
    cfg = _sonar() if clear_m is None else _sonar(f"encoder.sonar_clear_m={clear_m}")
    rng = np.random.default_rng(5)
    qs = rng.choice([0.0, 0.0, 1.0, -1.0], size=(2, 162, 3))
    qs[0] = 0.0
    qs[0, :81, 0], qs[0, 81:, 1] = 1.0, 1.0  # forward while clear, left while near: in and out of the band
    table_of = np.array([0, 1, 0, 1, 0, 1], dtype=np.int64)
    tasks = WallFollowTasks(cfg, "small_room", 40.0, 6)
    starts = tasks.starts.sample(rng, 6)
    fast = greedy_rollouts(tasks, qs, table_of, [np.random.default_rng([9, i]) for i in range(6)], starts)
    task = WallFollowTask(cfg, "small_room", 40.0)
    held = 0
    for i, r in enumerate(fast):
        slow = naive_train.stepwise_rollout(task, qs[table_of[i]], np.random.default_rng([9, i]), starts[i])
        assert r.states.tobytes() == slow.states.tobytes() and r.poses.tobytes() == slow.poses.tobytes()
        readings = tasks.world.sonar_scan(r.poses)
        assert np.array_equal(r.states >= 81, schmitt(readings, NEAR_M, clear_m) == 1)
        held += int((schmitt(readings, NEAR_M, clear_m) != schmitt(readings, NEAR_M, None)).sum())
    assert held > 0 if clear_m is not None else held == 0


def test_the_gymnasium_env_keeps_the_bit_as_the_oracle_does() -> None:
    """Forward while clear, left while near: the env's observations hold near through the band."""
    env = WallFollowEnv(config=_sonar("encoder.sonar_clear_m=0.6"), world="small_room")
    held = 0
    for seed in range(3):
        states, poses = [int(env.reset(seed=seed)[0])], [env.task.pose.copy()]
        for _ in range(200):
            obs, _, terminated, truncated, _ = env.step(1 if int(states[-1]) >= 81 else 0)
            states.append(int(obs))
            poses.append(env.task.pose.copy())
            if terminated or truncated:
                break
        readings = env.task.world.sonar_scan(np.array(poses))
        assert np.array_equal(np.array(states) >= 81, schmitt(readings, NEAR_M, CLEAR_M) == 1)
        held += int((schmitt(readings, NEAR_M, CLEAR_M) != schmitt(readings, NEAR_M, None)).sum())
    assert held > 0
    env.close()


def test_compiled_training_with_hysteresis_equals_the_stepwise_loop() -> None:
    """Episodes begun inside the kernel too (no snapshot due): each starts from the plain threshold."""
    cfg = apply_overrides(
        load_config("robust"),
        ["encoder.sonar=[6, 7]", "encoder.sonar_clear_m=0.6", "stages.0.episodes=12", "stages.1.episodes=1",
         "stages.1.max_episode_s=15", "snapshot_every=1000"],
    )  # fmt: skip
    compiled = train(cfg)
    stepwise = naive_train.train_stepwise(cfg)
    assert [e.row() for e in compiled.episodes] == stepwise.rows
    assert compiled.q.tobytes() == stepwise.q.tobytes() and compiled.visits[81:].sum() > 0
