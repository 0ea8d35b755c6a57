"""Failure-replay starts: probe poses come from the greedy policy's failures, the replay stage starts
only there, and it stays deterministic across batching and resume."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import wallfollow.run.train as train_module
from wallfollow.agent.policy import GreedyPolicy
from wallfollow.config import Config, StageConfig
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.run.checkpoint import load_checkpoint
from wallfollow.run.evaluate import rollout
from wallfollow.run.replay import failure_starts
from wallfollow.run.rundir import RunDir
from wallfollow.run.train import train, train_many
from wallfollow.task.task import WallFollowTask

SETS = ["stages.0.episodes=8", "stages.1.episodes=1", "stages.1.max_episode_s=20", "snapshot_every=4"]
REPLAY = StageConfig("replay", "small_room", 6, 0.1, 10.0, "failure_replay", 4, 30.0, 2.0)


def _cfg(seed: int = 0) -> Config:
    cfg = apply_overrides(load_config("paper"), [*SETS, f"seed={seed}"])
    return dataclasses.replace(cfg, stages=(*cfg.stages, REPLAY))


def test_failure_starts_are_poses_before_each_failure() -> None:
    """The all-zero Q table acts at random and fails often: one pose per failed probe, taken
    ``replay_before_s`` (8 states) before the failure on that probe's own trajectory."""
    cfg = _cfg()
    stage = dataclasses.replace(REPLAY, replay_probes=6, replay_probe_s=60.0)
    q = np.zeros((81, 3))
    poses = failure_starts(cfg, stage, q, np.random.default_rng(5))
    # the same probes again, by hand, from the same stream
    rng = np.random.default_rng(5)
    task = WallFollowTask(cfg, stage.world, stage.replay_probe_s)
    expected = []
    for start in task.starts.sample(rng, stage.replay_probes):
        r = rollout(task, GreedyPolicy(q), rng, start)
        if r.end == "stall":
            expected.append(r.poses[max(0, r.actions.size - 8)])
        elif r.end == "lost_wall":
            expected.append(r.poses[max(0, round(r.survival_s / 0.25) - 8)])
    assert len(expected) >= 3  # the check below has something to compare
    np.testing.assert_array_equal(poses, np.array(expected))
    assert not task.world.collides(poses).any()


def test_no_failure_gives_no_pose() -> None:
    """A probe that runs to its time cap contributes nothing."""
    cfg = _cfg()
    stage = dataclasses.replace(REPLAY, replay_probe_s=0.5)  # 2 states: nothing can fail in time
    assert failure_starts(cfg, stage, np.zeros((81, 3)), np.random.default_rng(0)).shape == (0, 3)


def test_replay_stage_starts_only_from_the_pool(monkeypatch: pytest.MonkeyPatch) -> None:
    pool = np.array([[-1.0, 0.2, 0.0], [1.5, -0.8, 1.0], [0.5, 0.9, -2.0]])
    calls: list[int] = []

    def fake(cfg: Config, stage: StageConfig, q: Any, rng: np.random.Generator, on: Any = None) -> Any:
        calls.append(1)
        assert on is not None and on.world_name == stage.world  # the probes share the stage's map
        return pool

    monkeypatch.setattr(train_module, "failure_starts", fake)
    result = train(_cfg())
    replayed = [e for e in result.episodes if e.stage == "replay"]
    assert len(replayed) == 6 and calls == [1]  # probed once, on entering the stage
    starts = {(e.start_x_m, e.start_y_m, e.start_theta_rad) for e in replayed}
    assert starts <= {tuple(p) for p in pool.tolist()}
    others = {(e.start_x_m, e.start_y_m) for e in result.episodes if e.stage != "replay"}
    assert not others & {(p[0], p[1]) for p in pool.tolist()}


def test_replay_is_identical_batched_and_resumed(tmp_path: Path) -> None:
    cfgs = [_cfg(seed) for seed in (0, 1)]
    together = train_many(cfgs)
    for cfg, res in zip(cfgs, together, strict=True):
        alone = train(cfg)
        assert res.q.tobytes() == alone.q.tobytes()
        assert [e.row() for e in res.episodes] == [e.row() for e in alone.episodes]
    # stop inside the replay stage (after episode 11 of 15), resume, compare with the uninterrupted run
    full = RunDir.create(tmp_path / "full")
    ref = train(cfgs[0], full)
    run = RunDir.create(tmp_path / "stopped")
    calls = iter(range(1, 100))
    first = train(cfgs[0], run, stop=lambda: next(calls) >= 11)
    assert first.stopped and len(first.episodes) == 11
    ck = load_checkpoint(run.checkpoint_path, cfgs[0], 81)
    assert ck.replay_stage == 2 and ck.replay_starts.shape[0] >= 1
    second = train(cfgs[0], run, resume=ck)
    assert second.q.tobytes() == ref.q.tobytes()
    assert run.episodes_path.read_bytes() == full.episodes_path.read_bytes()
