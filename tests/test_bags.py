"""ROS 2 bags: rollouts written as bags and read back by rosbags' own AnyReader, and recorded scans of other
lasers replayed through the encoder and the greedy policy."""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.interfaces import ConnectionExtRosbag2, QosDurability
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from tests.conftest import assert_one_line_error, box_grid
from wallfollow.agent.hand_written import rule_table
from wallfollow.agent.policy import GreedyPolicy
from wallfollow.app.cli import main
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.run.bag_replay import LaserMount, ScanGeometry, _mount_of_rotation, clean_ranges, replay_bag
from wallfollow.run.bag_writer import write_rollout_bag
from wallfollow.run.evaluate import Rollout, evaluate_policy, evaluation_starts
from wallfollow.run.rundir import save_npz
from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.laser import LaserSpec
from wallfollow.sim.maps import load_map
from wallfollow.sim.world import World
from wallfollow.task.encoding import CLASS_NAMES, StateEncoder
from wallfollow.task.reward import ACTION_NAMES
from wallfollow.task.task import WallFollowTask, action_commands

CFG = apply_overrides(load_config("paper"), ["laser.mount_x_m=0.12"])
ENCODER = StateEncoder(CFG.encoder)
RULE_Q = rule_table(ENCODER)
WORLD, EPISODES, MAX_S, SEED = "small_room", 2, 5.0, 3
CYCLE_NS = 50_000_000
TYPES = {
    "/scan": "sensor_msgs/msg/LaserScan",
    "/odom": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/map": "nav_msgs/msg/OccupancyGrid",
    "/cmd_vel": "geometry_msgs/msg/Twist",
    "/wallfollow/state": "std_msgs/msg/String",
}
STORE = get_typestore(Stores.ROS2_HUMBLE)  # the test's own message classes, not the package's


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Rollout], Path]:
    rollouts = evaluate_policy(CFG, GreedyPolicy(RULE_Q), WORLD, EPISODES, MAX_S, SEED)
    bag = tmp_path_factory.mktemp("bags") / "eval-bag"
    write_rollout_bag(bag, CFG, WORLD, rollouts)
    return rollouts, bag


def _read(bag: Path) -> tuple[dict[str, str], dict[str, list[tuple[int, Any]]], dict[str, Any]]:
    """(topic -> type, topic -> [(log time, message)], topic -> offered QoS profiles) by rosbags' reader."""
    with AnyReader([bag]) as reader:
        types = {t: str(info.msgtype) for t, info in reader.topics.items()}
        qos = {
            c.topic: c.ext.offered_qos_profiles
            for c in reader.connections
            if isinstance(c.ext, ConnectionExtRosbag2)
        }
        messages: dict[str, list[tuple[int, Any]]] = defaultdict(list)
        for conn, t, raw in reader.messages():
            messages[conn.topic].append((t, reader.deserialize(raw, conn.msgtype)))
    return types, messages, qos


def _simulated_cycles(episode: int, rollout: Rollout) -> tuple[np.ndarray, np.ndarray]:
    """(poses, scans) at every cycle of one rollout, made independently of the bag writer: the task's own
    reset at the same start, then the world stepped one cycle at a time under the rollout's actions."""
    task = WallFollowTask(CFG, WORLD, MAX_S)
    start = evaluation_starts(task, EPISODES, SEED)[episode]
    task.reset(np.random.default_rng(0), start)
    table = action_commands(CFG)
    poses, scans = [task.world.poses[0]], [task.world.scan()[0]]
    for a in rollout.actions:
        for _ in range(CFG.episode.cycles_per_state):
            task.world.step(table[a : a + 1], 1)
            poses.append(task.world.poses[0])
            scans.append(task.world.scan()[0])
    return np.array(poses), np.array(scans)


def _yaw(q: Any) -> float:
    return 2.0 * math.atan2(q.z, q.w)


def test_evaluate_bag_has_every_topic_with_its_type(evaluated: tuple[list[Rollout], Path]) -> None:
    rollouts, bag = evaluated
    types, messages, qos = _read(bag)
    assert types == TYPES
    cycles = sum(r.actions.size * CFG.episode.cycles_per_state for r in rollouts)
    states = sum(r.states.size for r in rollouts)
    counts = {t: len(m) for t, m in messages.items()}
    assert counts == {
        "/scan": cycles + len(rollouts), "/odom": cycles + len(rollouts), "/tf": cycles + len(rollouts),
        "/tf_static": 1, "/map": 1, "/cmd_vel": cycles, "/wallfollow/state": states,
    }  # fmt: skip
    for latched in ("/map", "/tf_static"):
        assert [p.durability for p in qos[latched]] == [QosDurability.TRANSIENT_LOCAL]


def test_one_scan_per_cycle_equal_to_the_simulators_stamped_every_50_ms(
    evaluated: tuple[list[Rollout], Path],
) -> None:
    rollouts, bag = evaluated
    _, messages, _ = _read(bag)
    scans = [m for _, m in messages["/scan"]]
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in scans])
    assert stamps[0] == 0
    assert (np.diff(stamps) == CYCLE_NS).all()
    assert [t for t, _ in messages["/scan"]] == stamps.tolist()  # recorded at the simulated time
    assert {m.header.frame_id for m in scans} == {"laser"}
    assert scans[0].angle_min == pytest.approx(-math.pi / 2) and scans[0].angle_max == pytest.approx(
        math.pi / 2
    )
    assert scans[0].angle_increment == pytest.approx(math.pi / 180)
    offset = 0
    for i, r in enumerate(rollouts):
        poses, expected = _simulated_cycles(i, r)
        assert np.array_equal(poses[:: CFG.episode.cycles_per_state], r.poses)
        got = np.stack([m.ranges for m in scans[offset : offset + poses.shape[0]]])
        assert got.shape == (poses.shape[0], 181)
        assert np.array_equal(got, expected.astype(np.float32))
        odom = [m for _, m in messages["/odom"][offset : offset + poses.shape[0]]]
        assert np.array_equal([[o.pose.pose.position.x, o.pose.pose.position.y] for o in odom], poses[:, :2])
        assert np.allclose([_yaw(o.pose.pose.orientation) for o in odom], poses[:, 2], atol=1e-12)
        tf = [m.transforms[0] for _, m in messages["/tf"][offset : offset + poses.shape[0]]]
        assert {(t.header.frame_id, t.child_frame_id) for t in tf} == {("odom", "base_link")}
        assert np.array_equal([t.transform.translation.x for t in tf], poses[:, 0])
        offset += poses.shape[0]


def test_static_frames_map_and_commands(evaluated: tuple[list[Rollout], Path]) -> None:
    rollouts, bag = evaluated
    _, messages, _ = _read(bag)
    static = {
        (t.header.frame_id, t.child_frame_id): t.transform for t in messages["/tf_static"][0][1].transforms
    }
    assert set(static) == {("map", "odom"), ("base_link", "laser")}
    mount = static[("base_link", "laser")]
    assert mount.translation.x == 0.12 and mount.translation.y == 0.0
    assert math.degrees(_yaw(mount.rotation)) == pytest.approx(45.0)
    assert _yaw(static[("map", "odom")].rotation) == 0.0
    grid = load_map(WORLD).grid
    occ = messages["/map"][0][1]
    assert (occ.info.width, occ.info.height) == (grid.shape[1], grid.shape[0])
    assert occ.info.resolution == np.float32(grid.resolution_m)  # float32 in the message
    assert (occ.info.origin.position.x, occ.info.origin.position.y) == grid.origin_m
    assert np.array_equal(occ.data.reshape(grid.shape), np.where(grid.occupied, 100, 0))
    table = action_commands(CFG)
    actions = np.concatenate([np.repeat(r.actions, CFG.episode.cycles_per_state) for r in rollouts])
    cmd = np.array([[m.linear.x, m.angular.z] for _, m in messages["/cmd_vel"]])
    assert np.array_equal(cmd, table[actions])


def test_state_messages_are_the_learners_view(evaluated: tuple[list[Rollout], Path]) -> None:
    rollouts, bag = evaluated
    _, messages, _ = _read(bag)
    records = [json.loads(m.data) for _, m in messages["/wallfollow/state"]]
    times = [t for t, _ in messages["/wallfollow/state"]]
    assert set(records[0]) == {"episode", "step", "time_s", "regions", "state", "action", "reward", "end"}
    k = 0
    t0 = 0
    for i, r in enumerate(rollouts):
        mine = records[k : k + r.states.size]
        assert [m["episode"] for m in mine] == [i] * r.states.size
        assert [m["step"] for m in mine] == list(range(r.states.size))
        assert [m["state"] for m in mine] == r.states.tolist()
        assert [m["regions"] for m in mine] == [[CLASS_NAMES[c] for c in ENCODER.decode(s)] for s in r.states]
        assert [m["action"] for m in mine] == [ACTION_NAMES[a] for a in r.actions] + [None]
        assert [m["reward"] for m in mine] == [None, *r.rewards.tolist()]
        assert [m["end"] for m in mine] == [""] * (r.states.size - 1) + [r.end]
        assert [m["time_s"] for m in mine] == pytest.approx([0.25 * j for j in range(r.states.size)])
        assert times[k : k + r.states.size] == [t0 + 5 * CYCLE_NS * j for j in range(r.states.size)]
        t0 += (5 * r.actions.size + 1) * CYCLE_NS
        k += r.states.size


def test_trace_is_the_steps_cycle_by_cycle_stall_included() -> None:
    """World.trace from a pose equals World.step from it, bit for bit, through a stall on a block that
    only the body hits (the laser does not see it: a table's legs)."""
    laser_grid = box_grid(4.0, 3.0)
    occupied = laser_grid.occupied.copy()
    occupied[70:90, 160:170] = True  # x 1.2..1.4 m, y -0.6..-0.2 m
    body_grid = OccupancyGrid(occupied, laser_grid.resolution_m, laser_grid.origin_m)
    world = World(laser_grid, 1, laser=LaserSpec(), body_grid=body_grid)
    world.set_poses(np.array([0.4, -0.4, 0.1]))  # heading for the block
    start = world.poses[0]
    commands = np.array([[0.5, 0.0]] * 6 + [[0.1, 0.5]] * 2)
    poses, stalled = world.trace(start, commands, 5)
    expected = []
    stalls = []
    for c in commands:
        stalls.append(bool(world.step(c[None], 5)[0]))
        expected.append(world.poses[0])
    assert np.array_equal(poses[4::5], np.array(expected))
    assert stalled.reshape(-1, 5).any(axis=1).tolist() == stalls
    assert any(stalls) and not all(stalls)
    assert np.array_equal(world.scan_at(poses[:3]), np.stack([_scan_at(world, p) for p in poses[:3]]))


def _scan_at(world: World, pose: np.ndarray) -> np.ndarray:
    world.set_poses(pose)
    out: np.ndarray = world.scan()[0]
    return out


# ---------------------------------------------------------------------------------------------------------
# reading recorded scans


def test_nearest_beams_wrap_a_full_circle_and_respect_a_partial_ones_edges() -> None:
    full = ScanGeometry(0.0, 2 * math.pi / 360, 360, 0.0, 10.0)
    assert full.nearest_beams(np.radians([-45.0, 0.0, 179.6, 359.7])).tolist() == [315, 0, 180, 0]
    half = ScanGeometry(-math.pi / 2, math.pi / 180, 181, 0.0, 10.0)
    assert half.nearest_beams(np.radians([-90.4, -90.6, 90.4, 90.6, 0.0])).tolist() == [0, -1, 180, -1, 90]
    clockwise = ScanGeometry(math.pi / 2, -math.pi / 180, 181, 0.0, 10.0)  # beam 0 at +90 deg
    assert clockwise.nearest_beams(np.radians([90.0, -90.0, 0.0, 91.0])).tolist() == [0, 180, 90, -1]


def test_ranges_follow_rep_117() -> None:
    geom = ScanGeometry(0.0, 0.1, 7, 0.1, 5.0)
    r = np.array([1.0, np.inf, np.nan, -np.inf, 0.05, 6.0, 5.0], dtype=np.float32)
    assert clean_ranges(r, geom, 8.0).tolist() == [1.0, 8.0, 8.0, 0.0, 8.0, 8.0, 5.0]


def test_an_upside_down_laser_mirrors_its_angles() -> None:
    yaw, roll = math.radians(30.0), math.pi
    # q = yaw about z, then roll about x
    q = (
        math.cos(yaw / 2) * math.sin(roll / 2),
        math.sin(yaw / 2) * math.sin(roll / 2),
        math.sin(yaw / 2) * math.cos(roll / 2),
        math.cos(yaw / 2) * math.cos(roll / 2),
    )
    mount = _mount_of_rotation(q, "test")
    assert mount.yaw_deg == pytest.approx(30.0) and mount.flipped
    assert np.degrees(mount.scan_angles_rad(np.array([40.0]))) == pytest.approx([-10.0])
    assert LaserMount(30.0, False, "").bearings_deg((-90.0, 90.0)) == (-60.0, 120.0)


def _write_scans(
    path: Path,
    ranges: np.ndarray,
    angle_min: float,
    increment: float,
    topic: str = "/scan",
    laser_yaw_deg: float | None = None,
) -> None:
    """A bag as a recording of another laser would be: LaserScans at 10 Hz in frame ``laser`` and, with
    ``laser_yaw_deg``, the mount base_link -> laser in /tf_static (written with rosbags, not the package)."""
    t = STORE.types
    time, header = t["builtin_interfaces/msg/Time"], t["std_msgs/msg/Header"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        scan_type = "sensor_msgs/msg/LaserScan"
        conn = writer.add_connection(topic, scan_type, typestore=STORE)
        if laser_yaw_deg is not None:
            tf_type = "tf2_msgs/msg/TFMessage"
            yaw = math.radians(laser_yaw_deg)
            mount = t["geometry_msgs/msg/TransformStamped"](
                header=header(stamp=time(sec=0, nanosec=0), frame_id="base_link"),
                child_frame_id="laser",
                transform=t["geometry_msgs/msg/Transform"](
                    translation=t["geometry_msgs/msg/Vector3"](x=0.1, y=0.0, z=0.2),
                    rotation=t["geometry_msgs/msg/Quaternion"](
                        x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
                    ),
                ),
            )
            tf = writer.add_connection("/tf_static", tf_type, typestore=STORE)
            writer.write(tf, 0, STORE.serialize_cdr(t[tf_type](transforms=[mount]), tf_type))
        for i, row in enumerate(ranges):
            stamp_ns = 1_700_000_000 * 10**9 + i * 100_000_000
            scan = t[scan_type](
                header=header(stamp=time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id="laser"),
                angle_min=angle_min, angle_max=angle_min + (row.size - 1) * increment,
                angle_increment=increment, time_increment=0.0, scan_time=0.1, range_min=0.05, range_max=12.0,
                ranges=row.astype(np.float32), intensities=np.zeros(0, dtype=np.float32),
            )  # fmt: skip
            writer.write(conn, stamp_ns, STORE.serialize_cdr(scan, scan_type))


def _lidar_ranges(n_scans: int, beams: int, sector: int, seed: int = 0) -> np.ndarray:
    """Ranges [m] in sectors of ``sector`` beams, each LOW, GOOD or HIGH at random (so the states vary), with
    the odd no-return (+inf) and invalid (NaN) reading and a few too-close ones (-inf), as 2D lidars
    report them."""
    rng = np.random.default_rng(seed)
    levels = rng.choice([0.3, 0.75, 2.0], (n_scans, -(-beams // sector)))
    r = np.repeat(levels, sector, axis=1)[:, :beams] + rng.uniform(-0.1, 0.1, (n_scans, beams))
    r[rng.random(r.shape) < 0.05] = np.inf
    r[rng.random(r.shape) < 0.02] = np.nan
    r[rng.random(r.shape) < 0.001] = -np.inf
    return r.astype(np.float32)


def _expected_states(ranges: np.ndarray, beam_of_bearing: np.ndarray) -> np.ndarray:
    """The encoder's states on the config's bearings picked from the recorded beams, REP 117 applied."""
    r = ranges.astype(np.float64)[:, beam_of_bearing]
    r = np.where(np.isposinf(r) | np.isnan(r), CFG.laser.max_range_m, np.where(np.isneginf(r), 0.0, r))
    bearings = LaserSpec(
        CFG.laser.fov_deg, CFG.laser.beams, mount_yaw_deg=CFG.laser.mount_yaw_deg
    ).bearings_deg
    states: np.ndarray = ENCODER.encode(ENCODER.regions.classify_ranges(r, bearings))
    return states


@pytest.mark.parametrize(
    ("beams", "increment_deg", "angle_min_deg", "laser_yaw_deg"),
    [
        (360, 1.0, 0.0, None),  # a 2D lidar's full circle from straight ahead, no /tf_static
        (360, 1.0, -180.0, None),  # the same from straight behind
        (360, 1.0, 0.0, 90.0),  # mounted turned, the yaw in /tf_static
        (1081, 0.25, -135.0, None),  # a Hokuyo-like 270 deg scan, a beam every quarter degree
    ],
)
def test_replay_of_other_lasers_equals_the_encoder_on_the_resampled_ranges(
    tmp_path: Path, beams: int, increment_deg: float, angle_min_deg: float, laser_yaw_deg: float | None
) -> None:
    ranges = _lidar_ranges(40, beams, sector=round(15 / increment_deg))  # 15 deg sectors
    bag = tmp_path / "lidar"
    increment = math.radians(increment_deg)
    _write_scans(bag, ranges, math.radians(angle_min_deg), increment, laser_yaw_deg=laser_yaw_deg)
    replay = replay_bag(CFG, RULE_Q, bag)
    bearings = np.arange(-45, 136)  # the paper's laser: 181 beams, one a degree, -45..135 from the heading
    offset = (bearings - (laser_yaw_deg or 0.0) - angle_min_deg) / increment_deg
    beam = np.rint(offset).astype(np.int64) % beams
    expected = _expected_states(ranges, beam)
    assert np.array_equal(replay.states, expected)
    assert len(set(expected.tolist())) > 10  # the scans are not all one state
    assert np.array_equal(replay.actions, RULE_Q[expected].argmax(axis=1))
    assert replay.mount.yaw_deg == pytest.approx(laser_yaw_deg or 0.0)
    assert (np.diff(replay.stamp_ns) == 100_000_000).all()


# ---------------------------------------------------------------------------------------------------------
# wallfollow replay-bag


@pytest.fixture(scope="module")
def rule_npz(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("q") / "rule.npz"
    save_npz(path, q=RULE_Q)
    return path


def _csv_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_replay_bag_of_an_evaluate_bag_takes_the_rollouts_states_and_adds_its_topics(
    evaluated: tuple[list[Rollout], Path], rule_npz: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rollouts, bag = evaluated
    out_csv, out_bag = tmp_path / "replay.csv", tmp_path / "replayed"
    args = ["replay-bag", str(bag), "--q", str(rule_npz), "--out", str(out_csv), "--bag", str(out_bag)]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "laser yaw 45 deg, /tf_static base_link -> laser" in printed
    rows = _csv_rows(out_csv)
    assert list(rows[0]) == ["scan", "log_time_ns", "stamp_ns", "R1", "R2", "R3", "R4", "state", "action"]
    offset = 0
    for r in rollouts:  # at each state's scan, the state the simulator encoded and the action it took
        n = CFG.episode.cycles_per_state * r.actions.size + 1
        mine = rows[offset : offset + n : CFG.episode.cycles_per_state]
        assert [int(row["state"]) for row in mine] == r.states.tolist()
        assert [row["action"] for row in mine[:-1]] == [ACTION_NAMES[a] for a in r.actions]
        offset += n
    assert offset == len(rows)
    states = np.array([int(row["state"]) for row in rows])
    lines = printed.splitlines()
    for state, count in zip(*np.unique(states, return_counts=True), strict=True):  # the share per state
        classes = "  ".join(f"{CLASS_NAMES[c]:4s}" for c in ENCODER.decode(int(state)))
        assert f"{state:5d}  {classes}  {count:5d}  {count / states.size:6.1%}" in lines
    types, messages, _ = _read(out_bag)
    _, original, _ = _read(bag)
    assert types == TYPES
    for topic in set(TYPES) - {"/wallfollow/state", "/cmd_vel"}:  # copied as they were
        assert [t for t, _ in messages[topic]] == [t for t, _ in original[topic]]
    assert [t for t, _ in messages["/wallfollow/state"]] == [t for t, _ in original["/scan"]]
    records = [json.loads(m.data) for _, m in messages["/wallfollow/state"]]
    assert [m["state"] for m in records] == states.tolist()
    assert {m["reward"] for m in records} == {None} and {m["episode"] for m in records} == {None}
    table = action_commands(CFG)
    actions = [ACTION_NAMES.index(row["action"]) for row in rows]
    assert np.array_equal([[m.linear.x, m.angular.z] for _, m in messages["/cmd_vel"]], table[actions])


def test_replay_bag_writes_its_csv_beside_the_bag_by_default(
    tmp_path: Path, rule_npz: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _write_scans(tmp_path / "lidar", _lidar_ranges(3, 360, 15), 0.0, 2 * math.pi / 360)
    assert main(["replay-bag", str(tmp_path / "lidar"), "--q", str(rule_npz)]) == 0
    assert len(_csv_rows(tmp_path / "lidar-replay.csv")) == 3
    assert "assumed: no transform from base_link to 'laser'" in capsys.readouterr().out


def test_replay_bag_refuses_scans_that_do_not_cover_the_regions(
    tmp_path: Path, rule_npz: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A laser facing ahead with 180 deg sees -90..90; the paper's regions need -45..135."""
    _write_scans(tmp_path / "ahead", _lidar_ranges(3, 181, 15), -math.pi / 2, math.pi / 180)
    rc = main(["replay-bag", str(tmp_path / "ahead"), "--q", str(rule_npz), "--out", str(tmp_path / "x.csv")])
    assert_one_line_error(rc, capsys.readouterr().err, "cover -90..90 deg from the heading")
    assert not (tmp_path / "x.csv").exists()
    rc = main(["replay-bag", str(tmp_path / "ahead"), "--q", str(rule_npz), "--out", str(tmp_path / "x.csv"),
               "--laser-yaw-deg", "45"])  # fmt: skip
    assert rc == 0  # turned by hand, the same scans cover them


def _bad_bag(kind: str, tmp_path: Path) -> tuple[Path, list[str], str]:
    """(bag, extra arguments, what the one-line error names) for each kind of bad bag."""
    good = tmp_path / "good"
    _write_scans(good, _lidar_ranges(20, 360, 15), 0.0, 2 * math.pi / 360)
    if kind == "missing topic":
        return (
            good,
            ["--scan-topic", "/base_scan"],
            "no topic /base_scan in the bag (its laser scans are on /scan)",
        )
    if kind == "wrong type":
        bag = tmp_path / "strings"
        with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            conn = writer.add_connection("/scan", "std_msgs/msg/String", typestore=STORE)
            writer.write(
                conn, 0, STORE.serialize_cdr(STORE.types["std_msgs/msg/String"](data="x"), conn.msgtype)
            )
        return bag, [], "topic /scan carries std_msgs/msg/String, not sensor_msgs/msg/LaserScan"
    if kind == "truncated":
        mcap = good / "good.mcap"
        mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
        return good, [], "not a readable bag"
    if kind == "not a bag":
        (tmp_path / "notes.txt").write_text("hello\n")
        return tmp_path / "notes.txt", [], "not a readable bag"
    if kind == "empty folder":
        (tmp_path / "empty").mkdir()
        return tmp_path / "empty", [], "not a readable bag"
    if kind == "no such path":
        return tmp_path / "nowhere", [], "no such bag"
    assert kind == "existing --bag"
    (tmp_path / "taken").mkdir()
    return good, ["--bag", str(tmp_path / "taken")], "exists; choose a new folder for the bag"


@pytest.mark.parametrize(
    "kind",
    [
        "missing topic",
        "wrong type",
        "truncated",
        "not a bag",
        "empty folder",
        "no such path",
        "existing --bag",
    ],
)
def test_bad_bags_are_one_line_exit_2(
    kind: str, tmp_path: Path, rule_npz: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag, extra, names = _bad_bag(kind, tmp_path)
    rc = main(["replay-bag", str(bag), "--q", str(rule_npz), "--out", str(tmp_path / "r.csv"), *extra])
    assert_one_line_error(rc, capsys.readouterr().err, names)


# ---------------------------------------------------------------------------------------------------------
# evaluate --bag, view --bag


def test_evaluate_bag_writes_the_rollouts_it_reports(
    rule_npz: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "eval-bag"
    args = ["evaluate", str(rule_npz), "--world", WORLD, "--episodes", "2", "--max-s", "5", "--seed", "3"]
    assert main([*args, "--json", "--bag", str(bag)]) == 0
    captured = capsys.readouterr()
    episodes = json.loads(captured.out)["episodes"]
    assert f"wrote {bag}: " in captured.err
    types, messages, _ = _read(bag)
    assert types == TYPES
    records = [json.loads(m.data) for _, m in messages["/wallfollow/state"]]
    for i, e in enumerate(episodes):
        mine = [m for m in records if m["episode"] == i]
        assert mine[-1]["time_s"] == pytest.approx(e["sim_s"]) and mine[-1]["end"] == e["end"]
    steps = sum(round(e["sim_s"] / 0.25) for e in episodes)
    assert len(messages["/scan"]) == 5 * steps + len(episodes)
    rc = main([*args, "--bag", str(bag)])  # the folder exists now: refused before any rollout
    assert_one_line_error(rc, capsys.readouterr().err, "exists; choose a new folder for the bag")


def test_view_bag_holds_the_episodes_shown(
    rule_npz: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """30 steps of 5 s episodes (20 steps each): one whole episode, then 10 steps of the next."""
    bag = tmp_path / "view-bag"
    args = ["view", str(rule_npz), "--world", WORLD, "--max-s", "5", "--record", str(tmp_path / "v.gif")]
    assert main([*args, "--steps", "30", "--bag", str(bag)]) == 0
    assert f"wrote {bag}: 152 scans" in capsys.readouterr().out  # 20 * 5 + 1 + 10 * 5 + 1
    _, messages, _ = _read(bag)
    records = [json.loads(m.data) for _, m in messages["/wallfollow/state"]]
    assert [(m["episode"], m["step"]) for m in records] == [(0, k) for k in range(21)] + [
        (1, k) for k in range(11)
    ]
    assert [m["end"] for m in records if m["end"]] == ["time"]  # the second was cut short
    assert len(messages["/scan"]) == 152


def test_scan_points_through_the_bags_own_frames_land_on_the_maps_walls(
    evaluated: tuple[list[Rollout], Path],
) -> None:
    """What a viewer of the bag draws: every beam's end, placed by /tf_static, /tf and the scan's angles
    alone, touches an obstacle cell of /map (within a cell: the ray stops at the cell's edge)."""
    _, bag = evaluated
    _, messages, _ = _read(bag)
    occ = messages["/map"][0][1]
    grid = occ.data.reshape(occ.info.height, occ.info.width) == 100
    near_wall = grid.copy()  # obstacle cells grown by one cell
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            near_wall |= np.roll(np.roll(grid, dy, axis=0), dx, axis=1)
    mount = next(t.transform for t in messages["/tf_static"][0][1].transforms if t.child_frame_id == "laser")
    mount_yaw = _yaw(mount.rotation)
    hits = 0
    for (_, tf), (_, scan) in list(zip(messages["/tf"], messages["/scan"], strict=True))[::7]:
        robot = tf.transforms[0].transform
        theta = _yaw(robot.rotation)
        r = scan.ranges.astype(np.float64)
        alpha = scan.angle_min + scan.angle_increment * np.arange(r.size) + mount_yaw
        bx = mount.translation.x + r * np.cos(alpha)  # in base_link
        by = mount.translation.y + r * np.sin(alpha)
        mx = robot.translation.x + bx * math.cos(theta) - by * math.sin(theta)  # in map (= odom)
        my = robot.translation.y + bx * math.sin(theta) + by * math.cos(theta)
        ix = np.floor((mx - occ.info.origin.position.x) / occ.info.resolution).astype(int)
        iy = np.floor((my - occ.info.origin.position.y) / occ.info.resolution).astype(int)
        returned = r < scan.range_max
        assert near_wall[iy[returned], ix[returned]].all()
        hits += int(returned.sum())
    assert hits > 1000
