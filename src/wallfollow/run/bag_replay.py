"""A learned table on recorded robot data: a bag's laser scans through the config's encoder and policy.

Each recorded ``sensor_msgs/msg/LaserScan`` (any beam count and field of view) is resampled onto the
config's own beams: the beam at each of the config's bearings (relative to the heading) is the recorded
beam nearest to it in angle, after turning the scan by the laser's yaw on the robot (from ``/tf_static``,
``base_link`` -> the scan's frame; or given; or 0). A scan that does not cover the config's regions is
refused. The resampled ranges are classified per region and encoded exactly as the simulator's are
(``RangeRegions.classify_ranges``, ``StateEncoder.encode``), and the greedy policy picks each scan's
action. Readings follow REP 117: +inf, NaN and readings outside [range_min, range_max] are no return
(the config's max range); -inf (too close) is 0 m.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import Connection, ConnectionExtRosbag2, MessageDefinitionFormat
from rosbags.rosbag2 import ReaderError, Writer

from wallfollow.agent.policy import GreedyPolicy
from wallfollow.config import Config
from wallfollow.errors import WallfollowError
from wallfollow.run import ros_msgs as msgs
from wallfollow.run.bag_writer import BagSummary, staged_bag
from wallfollow.run.ros_msgs import LaserScan, TFMessage
from wallfollow.sim.laser import LaserSpec
from wallfollow.sim.robot import RobotModel
from wallfollow.task.encoding import CLASS_NAMES, StateEncoder
from wallfollow.task.reward import action_name
from wallfollow.task.task import action_commands

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BASE_FRAMES = (msgs.BASE_FRAME, "base_footprint")  # the robot's frame, as REP 105 names it
_FULL_CIRCLE_TOL_RAD = 1e-6


@contextmanager
def open_bag(bag: Path) -> Iterator[AnyReader]:
    """An open reader of a rosbag2 folder (or an ``.mcap`` / ROS 1 ``.bag`` file); whatever is wrong
    with it, while opening or reading, becomes a one-line ``WallfollowError``."""
    bag = Path(bag)
    if not bag.exists():
        raise WallfollowError("no such bag", str(bag))
    try:
        with AnyReader([bag], default_typestore=msgs.TYPESTORE) as reader:
            yield reader
    except (AnyReaderError, ReaderError, OSError) as exc:
        text = " ".join(str(exc).split())
        raise WallfollowError(
            f"not a readable bag (truncated, corrupt or not a bag): {text}", str(bag)
        ) from None


def scan_connections(reader: AnyReader, topic: str) -> list[Connection]:
    """The connections of ``topic``, which must exist and carry LaserScans."""
    conns = [c for c in reader.connections if c.topic == topic]
    want = msgs.LaserScan.__msgtype__
    if not conns:
        scans = sorted({c.topic for c in reader.connections if c.msgtype == want})
        where = f"its laser scans are on {', '.join(scans)}" if scans else "it has no LaserScan topic"
        raise WallfollowError(f"no topic {topic} in the bag ({where}); choose one with --scan-topic")
    wrong = sorted({c.msgtype for c in conns if c.msgtype != want})
    if wrong:
        raise WallfollowError(f"topic {topic} carries {', '.join(wrong)}, not {want}")
    return conns


@dataclass(frozen=True)
class ScanGeometry:
    """Where a LaserScan's beams point, in its own frame, and its valid range."""

    angle_min_rad: float
    angle_increment_rad: float
    beams: int
    range_min_m: float
    range_max_m: float

    @classmethod
    def of(cls, scan: LaserScan) -> ScanGeometry:
        n = len(scan.ranges)
        inc = float(scan.angle_increment)
        if n == 0 or not (math.isfinite(inc) and math.isfinite(scan.angle_min)) or (n > 1 and inc == 0):
            raise WallfollowError(
                f"a LaserScan has {n} beams from {scan.angle_min} rad by {inc} rad: not a scan to resample"
            )
        return cls(float(scan.angle_min), inc, n, float(scan.range_min), float(scan.range_max))

    @property
    def full_circle(self) -> bool:
        return (
            self.beams > 1
            and self.beams * abs(self.angle_increment_rad) >= 2 * math.pi - _FULL_CIRCLE_TOL_RAD
        )

    def span_deg(self) -> tuple[float, float]:
        """(first, last) beam angle [deg] in the scan's frame, lowest first."""
        a = math.degrees(self.angle_min_rad)
        b = math.degrees(self.angle_min_rad + (self.beams - 1) * self.angle_increment_rad)
        return (min(a, b), max(a, b))

    def nearest_beams(self, angles_rad: FloatArray) -> IntArray:
        """Index of the beam nearest to each angle (in the scan's frame), -1 where no beam covers it
        (more than half an increment beyond the first or last beam of a scan short of a full circle)."""
        inc = abs(self.angle_increment_rad) if self.beams > 1 else 2 * _FULL_CIRCLE_TOL_RAD
        lowest = min(self.angle_min_rad, self.angle_min_rad + (self.beams - 1) * self.angle_increment_rad)
        d = np.mod(np.asarray(angles_rad, dtype=np.float64) - lowest, 2 * math.pi)  # in [0, 2 pi)
        k = np.rint(d / inc).astype(np.int64)
        last = self.beams - 1
        if self.full_circle:
            k %= self.beams
        else:
            before = d >= 2 * math.pi - inc / 2  # just below the first beam
            k = np.where(before, 0, np.where(k <= last, k, -1))
        if self.angle_increment_rad < 0:  # beams listed clockwise: count from the other end
            k = np.where(k >= 0, last - k, -1)
        return k


@dataclass(frozen=True)
class LaserMount:
    """The scan frame's yaw from the robot's heading, whether it is upside down, and how it was found."""

    yaw_deg: float
    flipped: bool
    source: str  # e.g. "/tf_static base_link -> laser", "--laser-yaw-deg", "assumed: ..."

    def scan_angles_rad(self, bearings_deg: FloatArray) -> FloatArray:
        """Angles in the scan's frame [rad] of bearings from the heading [deg]."""
        rel = np.asarray(bearings_deg, dtype=np.float64) - self.yaw_deg
        return np.radians(-rel if self.flipped else rel)

    def bearings_deg(self, scan_deg: tuple[float, float]) -> tuple[float, float]:
        """A span of scan-frame angles [deg] as bearings from the heading, lowest first."""
        ends = [self.yaw_deg + (-a if self.flipped else a) for a in scan_deg]
        return (min(ends), max(ends))


def _quat_mul(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def _mount_of_rotation(q: tuple[float, ...], source: str) -> LaserMount:
    """The yaw of the rotated x axis and whether the rotated z axis points down."""
    x, y, z, w = q
    xx, xy = 1 - 2 * (y * y + z * z), 2 * (x * y + z * w)  # the x axis's image, projected on the plane
    zz = 1 - 2 * (x * x + y * y)  # the z axis's image, its z
    return LaserMount(math.degrees(math.atan2(xy, xx)), zz < 0, source)


def static_parents(reader: AnyReader) -> dict[str, tuple[str, tuple[float, ...]]]:
    """child frame -> (parent frame, rotation quaternion (x, y, z, w)) from every ``/tf_static`` message."""
    conns = [
        c for c in reader.connections if c.topic == msgs.TF_STATIC and c.msgtype == msgs.TFMessage.__msgtype__
    ]
    parents: dict[str, tuple[str, tuple[float, ...]]] = {}
    for conn, _, raw in reader.messages(connections=conns) if conns else ():
        for tf in cast(TFMessage, reader.deserialize(raw, conn.msgtype)).transforms:
            r = tf.transform.rotation
            parents[tf.child_frame_id.lstrip("/")] = (tf.header.frame_id.lstrip("/"), (r.x, r.y, r.z, r.w))
    return parents


def find_mount(reader: AnyReader, frame: str, yaw_deg: float | None) -> LaserMount:
    """The laser's mount: given (``yaw_deg``), else composed along ``/tf_static`` from a base frame to
    ``frame``, else the scan frame taken as the robot's (yaw 0)."""
    if yaw_deg is not None:
        return LaserMount(float(yaw_deg), False, "given with --laser-yaw-deg")
    frame = frame.lstrip("/")
    if frame in BASE_FRAMES:
        return LaserMount(0.0, False, f"the scans are in {frame}")
    parents = static_parents(reader)
    q: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)
    node, seen = frame, {frame}
    while node in parents:
        parent, rotation = parents[node]
        q = _quat_mul(rotation, q)
        if parent in BASE_FRAMES:
            return _mount_of_rotation(q, f"/tf_static {parent} -> {frame}")
        if parent in seen:
            break
        node = parent
        seen.add(node)
    return LaserMount(0.0, False, f"assumed: no transform from base_link to {frame!r} in /tf_static")


def clean_ranges(ranges: NDArray[Any], geom: ScanGeometry, max_range_m: float) -> FloatArray:
    """Recorded ranges [m] as the simulator's laser reports them: no return -> ``max_range_m`` (REP 117:
    +inf, NaN, outside [range_min, range_max]), -inf (too close) -> 0, all clipped to [0, max_range_m]."""
    r = np.asarray(ranges, dtype=np.float64)
    valid = np.isfinite(r) & (r >= geom.range_min_m) & (r <= geom.range_max_m)
    out = np.where(valid, r, max_range_m)
    out[np.isneginf(r)] = 0.0
    return np.clip(out, 0.0, max_range_m)


class Resampler:
    """Recorded scans onto a config's beams and states, one index map per scan geometry."""

    def __init__(self, cfg: Config, mount: LaserMount, topic: str) -> None:
        lz = cfg.laser
        self.laser = LaserSpec(
            lz.fov_deg, lz.beams, lz.max_range_m, lz.mount_x_m, lz.mount_y_m, lz.mount_yaw_deg
        )
        self.encoder = StateEncoder(cfg.encoder)
        self.mount = mount
        self.topic = topic
        self._needed = self.encoder.regions.region_of_beam(self.laser.bearings_deg) >= 0
        self._maps: dict[ScanGeometry, IntArray] = {}

    def indices(self, geom: ScanGeometry) -> IntArray:
        """The recorded beam for each of the config's beams (-1 for beams outside every region)."""
        if geom not in self._maps:
            idx = geom.nearest_beams(self.mount.scan_angles_rad(self.laser.bearings_deg))
            idx[~self._needed] = -1
            if (idx[self._needed] < 0).any():
                raise WallfollowError(self._not_covered(geom))
            self._maps[geom] = idx
        return self._maps[geom]

    def _not_covered(self, geom: ScanGeometry) -> str:
        lo, hi = self.mount.bearings_deg(geom.span_deg())
        b = self.encoder.regions.bounds_deg
        return (
            f"the scans on {self.topic} cover {lo:g}..{hi:g} deg from the heading ({geom.beams} beams, laser "
            f"yaw {self.mount.yaw_deg:g} deg: {self.mount.source}) but the config's regions need "
            f"{b[0]:g}..{b[-1]:g} deg; give --laser-yaw-deg if the laser is mounted turned, or a config "
            "whose regions the scans cover"
        )

    def ranges(self, ranges: NDArray[Any], geom: ScanGeometry) -> FloatArray:
        """One recorded scan as the config's laser would have read it (beams outside the regions: max)."""
        idx = self.indices(geom)
        clean = clean_ranges(ranges, geom, self.laser.max_range_m)
        return np.where(idx >= 0, clean[np.maximum(idx, 0)], self.laser.max_range_m)

    def classes(self, resampled: FloatArray) -> NDArray[np.int8]:
        """Region classes (N, regions) of resampled scans (N, beams), as the simulator classifies them."""
        return self.encoder.regions.classify_ranges(resampled, self.laser.bearings_deg)


@dataclass(frozen=True)
class Replay:
    """What the greedy policy would have done on each recorded scan of one topic."""

    bag: Path
    topic: str
    frame: str
    mount: LaserMount
    geometry: ScanGeometry  # the first scan's
    log_ns: IntArray  # (N,) when each scan was recorded [ns]
    stamp_ns: IntArray  # (N,) each scan's header stamp [ns]
    classes: NDArray[np.int8]  # (N, regions)
    states: IntArray  # (N,)
    actions: IntArray  # (N,)

    def shares(self) -> list[tuple[int, int, float]]:
        """(state, scans, share of scans) of every state met, most frequent first (ties: lower state)."""
        values, counts = np.unique(self.states, return_counts=True)
        order = sorted(range(values.size), key=lambda i: (-int(counts[i]), int(values[i])))
        n = max(self.states.size, 1)
        return [(int(values[i]), int(counts[i]), int(counts[i]) / n) for i in order]


def replay_bag(
    cfg: Config,
    q: FloatArray,
    bag: Path,
    topic: str = msgs.SCAN,
    laser_yaw_deg: float | None = None,
    seed: int = 0,
) -> Replay:
    """Every LaserScan on ``topic`` of ``bag`` resampled onto ``cfg``'s regions, its state and the greedy
    action in ``q`` (ties broken from a Generator seeded with ``seed``)."""
    encoder = StateEncoder(cfg.encoder)
    if encoder.sonar is not None:
        raise WallfollowError(
            "a bag holds laser scans and no sonar: replay it with a config without one", "encoder.sonar"
        )
    if q.shape[0] != encoder.n_states:
        raise WallfollowError(f"Q has {q.shape[0]} states but the config's encoder has {encoder.n_states}")
    with open_bag(bag) as reader:
        conns = scan_connections(reader, topic)
        recorded = [
            (t, cast(LaserScan, reader.deserialize(raw, c.msgtype)))
            for c, t, raw in reader.messages(connections=conns)
        ]
        if not recorded:
            raise WallfollowError(f"topic {topic} has no messages", str(bag))
        frames = sorted({m.header.frame_id for _, m in recorded})
        if len(frames) > 1:
            raise WallfollowError(f"the scans on {topic} come in {len(frames)} frames: {', '.join(frames)}")
        mount = find_mount(reader, frames[0], laser_yaw_deg)
    resampler = Resampler(cfg, mount, topic)
    geometries = [ScanGeometry.of(m) for _, m in recorded]
    resampled = np.stack(
        [resampler.ranges(m.ranges, g) for (_, m), g in zip(recorded, geometries, strict=True)]
    )
    classes = resampler.classes(resampled)
    states = encoder.encode(classes)
    policy, rng = GreedyPolicy(q), np.random.default_rng(seed)
    actions = np.array([policy.act(int(s), rng) for s in states], dtype=np.int64)
    stamps = np.array([_stamp_ns(m.header.stamp) for _, m in recorded], dtype=np.int64)
    log_ns = np.array([t for t, _ in recorded], dtype=np.int64)
    return Replay(Path(bag), topic, frames[0], mount, geometries[0], log_ns, stamps, classes, states, actions)


def _stamp_ns(stamp: msgs.Time) -> int:
    return int(stamp.sec) * msgs.NS_PER_S + int(stamp.nanosec)


CSV_HEAD = ("scan", "log_time_ns", "stamp_ns")


def replay_csv(replay: Replay) -> str:
    """One row per scan: its index and times, each region's class, the state and the greedy action."""
    regions = [f"R{i + 1}" for i in range(replay.classes.shape[1])]
    lines = [",".join([*CSV_HEAD, *regions, "state", "action"])]
    for i in range(replay.states.size):
        classes = [CLASS_NAMES[int(c)] for c in replay.classes[i]]
        row = [str(i), str(int(replay.log_ns[i])), str(int(replay.stamp_ns[i])), *classes,
               str(int(replay.states[i])), action_name(int(replay.actions[i]))]  # fmt: skip
        lines.append(",".join(row))
    return "\n".join(lines) + "\n"


def write_replay_bag(replay: Replay, out: Path, cfg: Config) -> BagSummary:
    """A copy of the replayed bag with ``/wallfollow/state`` and ``/cmd_vel`` (the policy's, at each scan's
    time) added, in a new folder ``out``; the input's own topics of those names are left out."""
    robot = RobotModel(
        max_speed_mps=cfg.robot.max_speed_mps, max_turn_rate_degps=cfg.robot.max_turn_rate_degps
    )
    table = robot.clip(action_commands(cfg))
    with open_bag(replay.bag) as reader, staged_bag(out) as writer:
        if not reader.is2:
            raise WallfollowError("--bag copies a ROS 2 bag, and this is a ROS 1 bag", str(replay.bag))
        added = {
            t: writer.add_connection(t, msgs.TOPIC_TYPES[t], typestore=msgs.TYPESTORE)
            for t in (msgs.STATE, msgs.CMD_VEL)
        }
        copied = {
            (c.id, c.topic): _copy_connection(writer, reader, c)
            for c in reader.connections
            if c.topic not in added
        }
        i = 0
        for conn, t_ns, raw in reader.messages():
            if conn.topic in added:
                continue
            writer.write(copied[(conn.id, conn.topic)], t_ns, raw)
            if conn.topic == replay.topic and i < replay.states.size:
                s, a = int(replay.states[i]), int(replay.actions[i])
                time_s = (int(replay.stamp_ns[i]) - int(replay.stamp_ns[0])) / msgs.NS_PER_S
                state = msgs.state_message(
                    tuple(int(c) for c in replay.classes[i]), s, a, None, None, i, time_s
                )
                writer.write(added[msgs.STATE], t_ns, msgs.serialize(state))
                writer.write(added[msgs.CMD_VEL], t_ns, msgs.serialize(msgs.twist(*table[a])))
                i += 1
        counts = {c.topic: writer.counts[c.id] for c in writer.connections}
    return BagSummary(Path(out), counts, (int(replay.log_ns[-1]) - int(replay.log_ns[0])) / msgs.NS_PER_S)


def _copy_connection(writer: Writer, reader: AnyReader, conn: Connection) -> Connection:
    """``conn`` registered in ``writer`` with its definition, hash and offered QoS."""
    ext = conn.ext
    assert isinstance(ext, ConnectionExtRosbag2)  # reader.is2
    if conn.msgdef.format != MessageDefinitionFormat.NONE and conn.digest:
        return writer.add_connection(
            conn.topic,
            conn.msgtype,
            msgdef=conn.msgdef.data,
            rihs01=conn.digest,
            serialization_format=ext.serialization_format,
            offered_qos_profiles=ext.offered_qos_profiles,
        )
    return writer.add_connection(
        conn.topic,
        conn.msgtype,
        typestore=reader.typestore,
        serialization_format=ext.serialization_format,
        offered_qos_profiles=ext.offered_qos_profiles,
    )
