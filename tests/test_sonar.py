"""The sonar region: Stage's p3dx_sonar rays against a naive oracle, its fast class against its full
readings, its own layer (what lies between its height and the laser's), the encoder's extra digit, the
config's keys, and training with it."""

from __future__ import annotations

import dataclasses
import math
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from gymnasium.spaces import Discrete
from PIL import Image

from tests import naive, naive_train
from tests.conftest import random_grid
from wallfollow.agent.hand_written import rule_table
from wallfollow.app.env import WallFollowEnv
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.errors import WallfollowError
from wallfollow.experiments.plots import plot_value_function
from wallfollow.experiments.sweepfile import load_sweep
from wallfollow.run import runs
from wallfollow.run.evaluate import evaluate_many, greedy_rollouts
from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.laser import LaserSpec, RangeRegions
from wallfollow.sim.maps import load_map
from wallfollow.sim.sonar import CLEAR, NEAR, P3DX_SONAR_POSES, SonarRegion
from wallfollow.sim.world import World
from wallfollow.task.encoding import StateEncoder
from wallfollow.task.reward import reward_table
from wallfollow.task.task import WallFollowTask, WallFollowTasks, make_world

PAPER_REGIONS = RangeRegions((-45.0, -15.0, 15.0, 75.0, 135.0), 0.5, 1.0)
INCLUDE = Path(str(resources.files("wallfollow").joinpath("sim", "worlds", "wallfollow.inc")))
# A box whose top (0.21 m) lies between the sonar's rays (0.2 m: the built-in Pioneer carries no sonar
# ranger, so p3dx_sonar sits 0.03 m under its 0.22 m top, its rays 0.01 m up) and the laser's (0.23 m).
LOW_BOX = 'model( name "low" pose [ 0.5 0 0 0 ] size [ 0.3 0.3 0.21 ] )\n'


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


def _room(tmp_path: Path, models: str = "", name: str = "room.world") -> Path:
    """A 6 m x 4 m room (0.1 m walls) with the built-in worlds' Pioneer 3DX and ``models``."""
    walls = np.full((200, 300), 255, dtype=np.uint8)
    walls[:5, :] = walls[-5:, :] = walls[:, :5] = walls[:, -5:] = 0
    Image.fromarray(walls, mode="L").save(tmp_path / "room.png")
    world = tmp_path / name
    world.write_text(
        f'include "{INCLUDE}"\n'
        'floorplan( name "room" bitmap "room.png" size [ 6 4 0.5 ] )\n'
        'pioneer3dx( name "robot" pose [ -2 0 0 0 ] sicklaser( pose [ 0 0 0 45 ] ) )\n' + models,
        encoding="utf-8",
    )
    return world


def _occupied(grid: OccupancyGrid, x_m: float, y_m: float) -> bool:
    ix, iy = grid.world_to_cell(x_m, y_m)
    return bool(grid.contains(ix, iy) and grid.occupied[int(iy), int(ix)])


def test_a_box_between_the_sonar_and_the_laser_is_heard_and_hit_but_not_seen(tmp_path: Path) -> None:
    loaded, empty = load_map(_room(tmp_path, LOW_BOX)), load_map(_room(tmp_path, name="empty.world"))
    assert loaded.spec.laser_height_m == pytest.approx(0.23)
    assert loaded.spec.sonar_height_m == pytest.approx(0.2)
    assert not _occupied(loaded.grid, 0.5, 0.0)
    assert _occupied(loaded.sonar, 0.5, 0.0) and _occupied(loaded.body, 0.5, 0.0)
    assert loaded.models["model"] == {"models": 1, "laser": 0, "sonar": 1, "collision": 1, "skipped": {}}
    front = SonarRegion((3, 4), 0.4)  # +10 and -10 deg, from x = 0.166 m: the box's face is 0.35 m ahead
    cfg = apply_overrides(load_config("robust"), ["encoder.sonar=[3, 4]"])
    world = make_world(cfg, loaded)
    assert world.sonar == front and world.sonar_grid is loaded.sonar
    blind = World(loaded.grid, body_grid=loaded.body, sonar=front)  # the sonar on the laser's layer
    alone = make_world(cfg, empty)
    pose = np.array([[0.0, 0.0, 0.0]])
    for w in (world, blind, alone):
        w.set_poses(pose)
    classes = world.classify(PAPER_REGIONS)
    assert classes[0, -1] == NEAR
    assert blind.classify(PAPER_REGIONS)[0, -1] == CLEAR == alone.classify(PAPER_REGIONS)[0, -1]
    assert np.array_equal(classes[:, :-1], alone.classify(PAPER_REGIONS)[:, :-1])  # the laser: no box
    reading = world.sonar_scan()[0]
    expected = (0.35 - 0.166) / math.cos(math.radians(10.0))
    assert reading == pytest.approx([expected, expected], abs=loaded.grid.resolution_m)
    stalled = np.zeros(1, dtype=np.bool_)
    for _ in range(20):  # 1 s at 0.5 m/s: the body meets what the laser never showed
        stalled |= world.step(np.array([[0.5, 0.0]]))
    assert stalled[0] and world.poses[0, 0] < 0.35 - 0.2


def test_the_sonar_layer_is_the_laser_layer_when_nothing_lies_between_their_heights(
    tmp_path: Path,
) -> None:
    tall = load_map(_room(tmp_path, LOW_BOX.replace("0.21", "0.5")))
    assert tall.sonar_grid is None and tall.sonar is tall.grid
    cfg = apply_overrides(load_config("robust"), ["encoder.sonar=[6, 7]"])
    for loaded in (tall, load_map("small_room"), load_map("generated:3")):
        assert loaded.sonar is loaded.grid
        world = make_world(cfg, loaded)
        assert world.sonar_grid is world.grid
        args = world.sonar_args
        assert args is not None and args[0] is world.grid.free_radius  # no second field, no extra cost
    with pytest.raises(WallfollowError, match="sonar layer"):
        World(tall.grid, sonar_grid=OccupancyGrid(tall.grid.occupied[1:], 0.02, tall.grid.origin_m))


def test_sonar_rays_on_their_own_layer_agree_with_naive_oracle() -> None:
    """A sonar layer holding more than the laser's: readings and classes from it, the laser's from its own."""
    rng = np.random.default_rng(13)
    region = SonarRegion(tuple(range(16)), 0.4)
    differ = 0
    for _ in range(15):
        grid = random_grid(rng, int(rng.integers(20, 50)), int(rng.integers(20, 50)), 0.03)
        heard = OccupancyGrid(
            grid.occupied | (rng.random(grid.shape) < 0.06), grid.resolution_m, grid.origin_m
        )
        xmin, ymin, xmax, ymax = grid.bounds_m
        poses = np.stack(
            [rng.uniform(xmin, xmax, 25), rng.uniform(ymin, ymax, 25), rng.uniform(-4, 4, 25)], 1
        )
        world = World(grid, n_robots=25, sonar=region, sonar_grid=heard)
        plain = World(grid, n_robots=25, sonar=region)
        got = world.sonar_scan(poses)
        for n in range(25):
            ref = naive.sonar_readings(heard, poses[n], _transducers(region), 0.1, 5.0)
            assert np.all(np.abs(got[n] - ref) <= grid.resolution_m), (n, got[n], ref)
        differ += int((np.abs(got - plain.sonar_scan(poses)) > grid.resolution_m).sum())
        world.set_poses(poses)
        plain.set_poses(poses)
        classes = world.classify(PAPER_REGIONS)
        assert np.array_equal(classes[:, -1], region.classify_readings(got))
        assert np.array_equal(classes[:, :-1], plain.classify(PAPER_REGIONS)[:, :-1])
    assert differ > 500  # the layers differ where it counts: the test reads the sonar's, not the laser's


def test_compiled_rollouts_with_a_sonar_layer_equal_the_stepwise_loop(tmp_path: Path) -> None:
    """The compiled episodes take the sonar's layer in its kernel group, as the stepwise loop does."""
    boxes = "".join(
        f"model( pose [ {x} {y} 0 0 ] size [ 0.3 0.3 0.21 ] )\n"
        for x, y in ((-1.0, 1.6), (1.0, -1.6), (2.6, 0.0), (0.0, 0.0), (-2.6, 1.0), (1.5, 0.8), (-1.2, -0.8))
    )
    path = str(_room(tmp_path, boxes))
    assert load_map(path).sonar_grid is not None
    cfg = apply_overrides(load_config("robust"), ["encoder.sonar=[3, 4]"])  # the front: boxes ahead
    rng = np.random.default_rng(3)
    qs = np.stack([rule_table(StateEncoder(cfg.encoder)), rng.choice([0.0, 0.0, 1.0, -1.0], size=(162, 3))])
    table_of = np.array([0, 1, 0, 1], dtype=np.int64)
    tasks = WallFollowTasks(cfg, path, 30.0, 4)
    starts = tasks.starts.sample(rng, 4)
    fast = greedy_rollouts(tasks, qs, table_of, [np.random.default_rng([7, i]) for i in range(4)], starts)
    task = WallFollowTask(cfg, path, 30.0)
    for i, r in enumerate(fast):
        slow = naive_train.stepwise_rollout(task, qs[table_of[i]], np.random.default_rng([7, i]), starts[i])
        assert r.poses.tobytes() == slow.poses.tobytes() and r.states.tobytes() == slow.states.tobytes()
        assert r.end == slow.end
    assert sum(int((r.states >= 81).sum()) for r in fast) >= 10  # near the boxes the laser does not see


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
    alone and with transducers 6 and 7; the last is the generalist before unseen_combined's changes (M6)."""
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
    combined = load_sweep(path.with_name("unseen_combined.toml")).configs
    assert dataclasses.replace(generalist, name="x") == dataclasses.replace(
        combined[("robust", "generalist before M6")], name="x"
    )
    earlier = load_sweep(path.with_name("unseen_generalist.toml")).configs[("robust", "generalist")]
    assert configs[("robust", "generalist without the sonar")] == earlier
