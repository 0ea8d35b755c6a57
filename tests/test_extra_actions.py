"""Extra actions (``actions.extra_mps`` / ``extra_degps``, issue 15: a left arc that re-finds the wall):
config errors, the action table, eq. 3's reward for them, Q's columns through training, resume and
evaluation, the hand-written rule and the Gymnasium env; a config without them is what it was."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces

from wallfollow.agent.hand_written import rule_table
from wallfollow.app.env import WallFollowEnv
from wallfollow.config import BUILTIN_CONFIGS, Config
from wallfollow.config_io import apply_overrides, from_toml_text, load_config, to_toml
from wallfollow.errors import WallfollowError
from wallfollow.run.checkpoint import load_checkpoint
from wallfollow.run.evaluate import evaluate_many
from wallfollow.run.rundir import RunDir, save_npz
from wallfollow.run.runs import load_policy
from wallfollow.run.train import train
from wallfollow.task.encoding import GOOD, HIGH, LOW, StateEncoder
from wallfollow.task.reward import action_name
from wallfollow.task.task import WallFollowTasks, action_commands

ARC = ["actions.extra_mps=[0.3]", "actions.extra_degps=[30.0]"]
TINY = ["stages.0.episodes=6", "stages.1.episodes=2", "stages.1.max_episode_s=20", "snapshot_every=3"]


def _cfg(*sets: str, base: str = "robust") -> Config:
    return apply_overrides(load_config(base), list(sets))


@pytest.mark.parametrize(
    ("sets", "key", "message"),
    [
        (["actions.extra_mps=[0.3]"], "actions.extra_degps", "must be set together"),
        (["actions.extra_degps=[30.0]"], "actions.extra_mps", "must be set together"),
        (["actions.extra_mps=[]", "actions.extra_degps=[]"], "actions.extra_mps", "1 to 6 speeds"),
        (["actions.extra_mps=[0.3]", "actions.extra_degps=[30, 20]"], "actions.extra_degps", "one turn rate"),
        (["actions.extra_mps=[0.6]", "actions.extra_degps=[30]"], "actions.extra_mps.0", "robot.max_speed"),
        (["actions.extra_mps=[-0.1]", "actions.extra_degps=[30]"], "actions.extra_mps.0", "must be in"),
        (["actions.extra_mps=[0.3, 0.2]", "actions.extra_degps=[30, -91]"], "actions.extra_degps.1", "-90"),
        (["actions.extra_mps=[0.0]", "actions.extra_degps=[0.0]"], "actions.extra_mps.0", "stand still"),
        ([f"actions.extra_mps=[{', '.join(['0.1'] * 7)}]", f"actions.extra_degps=[{', '.join(['1'] * 7)}]"],
         "actions.extra_mps", "1 to 6"),
        (["actions.extra_mps=0.3", "actions.extra_degps=[30]"], "actions.extra_mps", "must be a list"),
    ],
)  # fmt: skip
def test_bad_extra_actions_name_the_key(sets: list[str], key: str, message: str) -> None:
    with pytest.raises(WallfollowError) as info:
        _cfg(*sets)
    assert info.value.where == key and message in info.value.message


def test_configs_without_extra_actions_resolve_as_before() -> None:
    """No extra action: three actions and no new key in the resolved TOML (so config.toml, its digest in
    checkpoints and a sweep's record of its config stay byte-identical); with one, it round-trips."""
    for name in BUILTIN_CONFIGS:
        cfg = load_config(name)
        assert cfg.actions.n_actions == 3 and "extra" not in to_toml(cfg)
        assert action_commands(cfg).shape == (3, 2)
    cfg = _cfg(*ARC)
    assert from_toml_text(to_toml(cfg), "x.toml") == cfg and cfg.actions.n_actions == 4


def test_the_arc_drives_forward_and_turns_left() -> None:
    """Action 3 is (0.3 m/s, +30 deg/s), after the paper's three; a right arc has a negative rate."""
    table = action_commands(_cfg("actions.extra_mps=[0.3, 0.2]", "actions.extra_degps=[30, -20]"))
    assert table.shape == (5, 2)
    np.testing.assert_allclose(table[3], [0.3, math.radians(30.0)])
    np.testing.assert_allclose(table[4], [0.2, math.radians(-20.0)])
    assert [action_name(a) for a in range(5)] == ["forward", "left", "right", "arc", "arc2"]


def test_the_arc_is_paid_as_a_turn() -> None:
    """Eq. 3: in the band the arc earns a turn's +0.25 (0 under no_turn_reward), not forward's +2; LOW and
    leaving the band cost it what they cost any action."""
    for variant, in_band in (("paper", 0.25), ("no_turn_reward", 0.0)):
        tasks = WallFollowTasks(_cfg(*ARC, f"reward.variant={variant}"), "small_room", 10.0)
        enc = tasks.encoder
        assert tasks.rewards.shape == (81, 4, 2)
        good = enc.encode(np.array([[HIGH, HIGH, HIGH, GOOD]]))[0]
        low = enc.encode(np.array([[LOW, HIGH, HIGH, GOOD]]))[0]
        lost = enc.encode(np.array([[HIGH, HIGH, HIGH, HIGH]]))[0]
        np.testing.assert_array_equal(tasks.rewards[good, :, 0], [2.0, in_band, in_band, in_band])
        assert tasks.rewards[low, 3, 1] == -1.0 and tasks.rewards[lost, 3, 1] == -1.0
        assert tasks.rewards[lost, 3, 0] == 0.0


def test_the_arc_moves_on_a_circle_of_v_over_omega() -> None:
    """Held for one state (0.25 s) from a pose with room around it, the arc turns 7.5 deg and moves the
    chord of a 0.573 m circle; a step of the task drives it, not a turn's creep."""
    cfg = _cfg(*ARC)
    tasks = WallFollowTasks(cfg, "hospital", 10.0)
    rngs = [np.random.default_rng(0)]
    robot = np.zeros(1, dtype=np.int64)
    tasks.reset(robot, rngs)
    start = tasks.world.poses[0].copy()
    tasks.step(robot, np.array([3]), rngs)
    end = tasks.world.poses[0]
    if tasks.world.poses[0].tolist() == start.tolist():  # pragma: no cover - a start against a wall
        pytest.skip("the start pose was blocked")
    radius_m, turn_rad = 0.3 / math.radians(30.0), math.radians(30.0) * 0.25
    assert (end[2] - start[2]) % (2 * math.pi) == pytest.approx(turn_rad, abs=1e-9)
    chord_m = 2 * radius_m * math.sin(turn_rad / 2)
    assert math.dist(end[:2], start[:2]) == pytest.approx(chord_m, rel=1e-6)


def test_training_with_the_arc_learns_four_columns_and_resumes(tmp_path: Path) -> None:
    """A short training: Q (81, 4) with the arc taken and updated, a checkpoint of that shape that resumes
    bit-identically, and a greedy evaluation that can take it."""
    cfg = _cfg(*ARC, *TINY)
    full = RunDir.create(tmp_path / "full")
    ref = train(cfg, full)
    assert ref.q.shape == (81, 4) and ref.visits[:, 3].sum() > 0 and np.any(ref.q[:, 3] != 0.0)
    run = RunDir.create(tmp_path / "stopped")
    assert train(cfg, run, stop=iter([False] * 3 + [True] * 100).__next__).stopped
    ck = load_checkpoint(run.checkpoint_path, cfg, 81)
    assert ck.q.shape == (81, 4)
    resumed = train(cfg, run, resume=ck)
    np.testing.assert_array_equal(resumed.q, ref.q)
    assert run.episodes_path.read_bytes() == full.episodes_path.read_bytes()
    with pytest.raises(WallfollowError, match=r"'q' must be float64 \(81, 3\)"):
        load_checkpoint(run.checkpoint_path, load_config("robust"), 81)
    q = np.zeros((81, 4))
    q[:, 3] = 1.0  # always the arc
    rollouts = evaluate_many(cfg, q[None], "small_room", 2, 5.0, seed=0)[0]
    assert all(set(r.actions.tolist()) == {3} for r in rollouts)


def test_a_q_table_must_have_the_configs_actions(tmp_path: Path) -> None:
    """A three-action Q under a config with an arc (or the reverse) is refused, naming the file."""
    path = tmp_path / "q.npz"
    save_npz(path, q=np.zeros((81, 3)))
    cfg_path = tmp_path / "arc.toml"
    cfg_path.write_text(to_toml(_cfg(*ARC)), encoding="utf-8")
    with pytest.raises(WallfollowError, match="Q has 3 actions but the config has 4") as info:
        load_policy(path, cfg_path)
    assert info.value.where == str(path)
    save_npz(path, q=np.zeros((81, 4)))
    assert load_policy(path, cfg_path).q.shape == (81, 4)
    with pytest.raises(WallfollowError, match="Q has 4 actions but the config has 3"):
        load_policy(path, "robust")


def test_the_rule_keeps_its_three_actions() -> None:
    """The hand-written rule on a config with an arc: the arc's column is 0, so greedy never takes it."""
    table = rule_table(StateEncoder(_cfg(*ARC).encoder), 4)
    assert table.shape == (81, 4) and not table[:, 3].any()
    np.testing.assert_array_equal(table[:, :3], rule_table(StateEncoder(load_config("robust").encoder)))


def test_the_env_offers_the_arc() -> None:
    """Discrete(4) with an arc; action 3 steps; 4 is refused naming the actions."""
    env = WallFollowEnv(_cfg(*ARC), world="small_room", max_episode_s=5.0)
    assert env.action_space == spaces.Discrete(4)
    env.reset(seed=0)
    env.step(3)
    with pytest.raises(WallfollowError, match=r"Discrete\(4\) \(0 forward, 1 left, 2 right, 3 arc\)"):
        env.step(4)
    assert WallFollowEnv(load_config("robust"), world="small_room").action_space == spaces.Discrete(3)
