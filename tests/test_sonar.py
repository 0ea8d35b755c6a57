"""The sonar region: Stage's p3dx_sonar rays against a naive oracle, its fast class against its full
readings, the encoder's extra digit, the config's keys, and training with it."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from gymnasium.spaces import Discrete

from tests import naive
from tests.conftest import random_grid
from wallfollow.agent.hand_written import rule_table
from wallfollow.app.env import WallFollowEnv
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.errors import WallfollowError
from wallfollow.experiments.plots import plot_value_function
from wallfollow.experiments.sweepfile import load_sweep
from wallfollow.run import runs
from wallfollow.run.evaluate import evaluate_many
from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.laser import LaserSpec, RangeRegions
from wallfollow.sim.sonar import P3DX_SONAR_POSES, SonarRegion
from wallfollow.sim.world import World
from wallfollow.task.encoding import StateEncoder
from wallfollow.task.reward import reward_table

PAPER_REGIONS = RangeRegions((-45.0, -15.0, 15.0, 75.0, 135.0), 0.5, 1.0)


def _transducers(region: SonarRegion) -> np.ndarray:
    return np.column_stack([region.origins_m, np.radians(region.yaws_deg)])


def test_ring_is_stage_p3dx_sonar() -> None:
    assert len(P3DX_SONAR_POSES) == 16
    assert P3DX_SONAR_POSES[6] == (
        0.114,
        -0.119,
        -50.0,
    )  # pioneer.inc: p3dxsonar( pose [ 0.114 -0.119 0 -50 ] )
    assert P3DX_SONAR_POSES[7] == (0.069, -0.136, -90.0)
    region = SonarRegion((6, 7), 0.4)
    assert (region.min_range_m, region.max_range_m) == (0.1, 5.0)  # view [0.1 5.0 30]


def test_wall_to_the_right_reads_from_the_transducer() -> None:
    occ = np.zeros((200, 200), dtype=np.bool_)
    occ[:50, :] = True  # obstacle below y = -1.0 m (origin -2 m, 0.02 m cells)
    world = World(OccupancyGrid(occ, 0.02, (-2.0, -2.0)), sonar=SonarRegion((7,), 0.4))
    world.set_poses(np.array([[0.0, 0.0, 0.0]]))
    # Transducer 7 sits at y = -0.136 m and looks straight right: the wall is 1.0 - 0.136 m away.
    assert world.sonar_scan()[0, 0] == pytest.approx(1.0 - 0.136, abs=1e-9)
    world.set_poses(np.array([[0.0, -0.6, 0.0]]))
    assert world.sonar_scan()[0, 0] == pytest.approx(0.4 - 0.136, abs=1e-9)
    assert world.classify(PAPER_REGIONS)[0, -1] == 1  # near: 0.264 m < 0.4 m
    world.set_poses(np.array([[0.0, -0.9, 0.0]]))  # 0.1 m - 0.136 m: the transducer is in the wall's cell
    assert world.sonar_scan()[0, 0] == 0.1  # floored at the minimum range, as Stage does


def test_sonar_rays_agree_with_naive_oracle() -> None:
    rng = np.random.default_rng(11)
    region = SonarRegion(tuple(range(16)), 0.4)
    checked = 0
    for _ in range(20):
        grid = random_grid(
            rng, int(rng.integers(20, 50)), int(rng.integers(20, 50)), float(rng.uniform(0.02, 0.1))
        )
        xmin, ymin, xmax, ymax = grid.bounds_m
        poses = np.stack(
            [rng.uniform(xmin, xmax, 25), rng.uniform(ymin, ymax, 25), rng.uniform(-4, 4, 25)], 1
        )
        world = World(grid, n_robots=25, sonar=region)
        got = world.sonar_scan(poses)
        for n in range(25):
            ref = naive.sonar_readings(grid, poses[n], _transducers(region), 0.1, 5.0)
            assert np.all(np.abs(got[n] - ref) <= grid.resolution_m), (n, got[n], ref)
        checked += got.size
    assert checked >= 8000


def test_fast_sonar_class_equals_its_full_readings_and_leaves_the_laser_alone() -> None:
    rng = np.random.default_rng(12)
    for _ in range(20):
        grid = random_grid(rng, 60, 50, float(rng.uniform(0.01, 0.05)))
        near_m = float(rng.uniform(0.15, 1.5))
        region = SonarRegion(tuple(int(t) for t in rng.choice(16, 3, replace=False)), near_m)
        plain, with_sonar = World(grid, n_robots=200), World(grid, n_robots=200, sonar=region)
        xmin, ymin, xmax, ymax = grid.bounds_m
        poses = np.stack(
            [rng.uniform(xmin, xmax, 200), rng.uniform(ymin, ymax, 200), rng.uniform(-4, 4, 200)], 1
        )
        plain.set_poses(poses)
        with_sonar.set_poses(poses)
        classes = with_sonar.classify(PAPER_REGIONS)
        assert classes.shape == (200, 5)
        assert np.array_equal(classes[:, :4], plain.classify(PAPER_REGIONS))
        full = region.classify_readings(with_sonar.sonar_scan())
        assert np.array_equal(classes[:, 4], full)
        assert 0 < full.sum() < 200  # both classes occur
        # The step's fast path gives the same as classify (no cycles: the robots stay put).
        _, stepped = with_sonar.step_classify(np.zeros((200, 2)), 0, PAPER_REGIONS)
        assert np.array_equal(stepped, classes)


def test_sonar_region_checks_its_input() -> None:
    with pytest.raises(WallfollowError, match="indices 0-15"):
        SonarRegion((16,), 0.4)
    with pytest.raises(WallfollowError, match="distinct"):
        SonarRegion((6, 6), 0.4)
    with pytest.raises(WallfollowError, match="near_m"):
        SonarRegion((6,), 0.05)
    grid = random_grid(np.random.default_rng(0))
    with pytest.raises(WallfollowError, match="noise-free"):
        World(grid, laser=LaserSpec(noise_std_m=0.01), sonar=SonarRegion((6,), 0.4))


def test_encoder_adds_a_binary_digit_above_the_laser_states() -> None:
    cfg = apply_overrides(load_config("robust"), ["encoder.sonar=[6, 7]"])
    enc, plain = StateEncoder(cfg.encoder), StateEncoder(load_config("robust").encoder)
    assert (enc.n_states, plain.n_states) == (162, 81)
    classes = np.array([[2, 1, 0, 1, 0], [2, 1, 0, 1, 1]], dtype=np.int8)
    s = enc.encode(classes)
    assert s[0] == plain.encode(classes[:1, :4])[0] and s[1] == s[0] + 81
    assert (
        enc.decode(int(s[1])) == (2, 1, 0, 1) and enc.sonar_near(int(s[1])) and not enc.sonar_near(int(s[0]))
    )
    assert enc.label(int(s[1])).endswith("R4=GOOD S=NEAR")
    assert np.array_equal(enc.reward_classes, np.tile(plain.reward_classes, 2))
    assert math.isclose(cfg.encoder.sonar_near, 0.4)


def test_reward_is_the_papers_on_the_laser_regions() -> None:
    cfg = apply_overrides(load_config("robust"), ["encoder.sonar=[6, 7]"])
    table = reward_table(cfg.reward, StateEncoder(cfg.encoder))
    plain = reward_table(cfg.reward, StateEncoder(load_config("robust").encoder))
    assert np.array_equal(table, np.concatenate([plain, plain]))  # near or clear: the same reward


def test_hand_written_rule_ignores_the_sonar_and_drives_as_without_it() -> None:
    rule = load_config("robust")
    with_sonar = apply_overrides(rule, ["encoder.sonar=[6, 7]"])
    q_plain = rule_table(StateEncoder(rule.encoder))
    q_sonar = rule_table(StateEncoder(with_sonar.encoder))
    assert np.array_equal(q_sonar, np.tile(q_plain, (2, 1)))
    a = evaluate_many(rule, [q_plain], "hospital", episodes=3, max_s=60.0)[0]
    b = evaluate_many(with_sonar, [q_sonar], "hospital", episodes=3, max_s=60.0)[0]
    for ra, rb in zip(a, b, strict=True):
        assert np.array_equal(ra.poses, rb.poses) and ra.end == rb.end
        assert np.array_equal(ra.states, rb.states % 81)
    assert any((r.states >= 81).any() for r in b)  # the sonar did read near on the way


def test_short_training_with_sonar_learns_in_both_halves(tmp_path: Path) -> None:
    cfg = apply_overrides(
        load_config("robust"), ["encoder.sonar=[6, 7]", "stages.0.episodes=40", "stages.1.episodes=2"]
    )
    first = runs.train_new(cfg, tmp_path / "a")[0]
    again = runs.train_new(cfg, tmp_path / "b")[0]
    assert first.q.shape == (162, 3) and np.array_equal(first.q, again.q)  # deterministic
    visits = first.visits.sum(axis=1)
    assert visits[:81].sum() > 0 and visits[81:].sum() > 0
    assert plot_value_function([(42, first.q, first.visits)], tmp_path / "v.png", "sonar").is_file()
    rollouts = evaluate_many(cfg, [first.q], "small_room", episodes=2, max_s=20.0)[0]
    assert all(r.states.max() < 162 for r in rollouts)


def test_gymnasium_observation_space_grows_with_the_sonar() -> None:
    cfg = apply_overrides(load_config("robust"), ["encoder.sonar=[6, 7]"])
    env = WallFollowEnv(config=cfg)
    assert env.observation_space == Discrete(162)
    obs, _ = env.reset(seed=0)
    assert 0 <= int(obs) < 162
    env.close()


def test_the_sonar_sweep_adds_only_the_sonar_to_robust_and_to_the_generalist() -> None:
    """unseen_sonar: robust and the generalist as it was before the sonar (unseen_generalist's), each
    alone and with transducers 6 and 7; the last is the shipped generalist."""
    path = Path(runs.__file__).parents[1] / "configs" / "sweeps" / "unseen_sonar.toml"
    configs = load_sweep(path).configs
    pairs = [("robust, laser only", "robust, laser + sonar 6, 7 (near < 0.4 m)"),
             ("generalist without the sonar", "generalist (laser + sonar 6, 7)")]  # fmt: skip
    assert sorted(configs) == sorted(("robust", v) for pair in pairs for v in pair)
    for plain_name, sonar_name in pairs:
        plain, sonar = configs[("robust", plain_name)], configs[("robust", sonar_name)]
        assert plain.encoder.sonar is None and sonar.encoder.sonar == (6, 7)
        assert dataclasses.replace(sonar, encoder=plain.encoder) == plain
    assert configs[("robust", "robust, laser only")] == load_config("robust")
    generalist = configs[("robust", "generalist (laser + sonar 6, 7)")]
    assert dataclasses.replace(generalist, name="generalist") == load_config("generalist")
    earlier = load_sweep(path.with_name("unseen_generalist.toml")).configs[("robust", "generalist")]
    assert configs[("robust", "generalist without the sonar")] == earlier
