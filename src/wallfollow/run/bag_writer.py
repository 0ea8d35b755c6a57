"""Greedy rollouts as a ROS 2 bag (rosbag2 layout, MCAP storage), to open a run in Foxglove or RViz.

A rollout records the pose at every state (every 5 control cycles); the bag has one scan per cycle, so
each rollout is simulated again cycle by cycle from its start pose under the actions it took
(``World.trace``, bit for bit the steps the task took) and every 5th pose is checked against the rollout's.
The rollouts of one bag follow each other in time, each starting one cycle after the previous one's last
scan, so that header stamps rise by exactly one cycle (0.05 s) from the first scan to the last.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from rosbags.interfaces import Connection
from rosbags.rosbag2 import Writer, WriterError
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin

from wallfollow.config import Config
from wallfollow.errors import WallfollowError
from wallfollow.run import ros_msgs as msgs
from wallfollow.run.evaluate import Rollout
from wallfollow.sim.maps import load_map
from wallfollow.sim.world import World
from wallfollow.task.encoding import StateEncoder
from wallfollow.task.task import action_commands, make_world

FloatArray = NDArray[np.float64]
# rosbag2 metadata version 8: the offered QoS profiles as a YAML string, as Humble's own bags have them.
BAG_VERSION: Literal[8] = 8


@dataclass(frozen=True)
class CycleTrace:
    """One rollout cycle by cycle: n cycles, n + 1 poses (the start, then the pose after each cycle)."""

    poses: FloatArray  # (n + 1, 3): x [m], y [m], theta [rad]
    commands: FloatArray  # (n, 2): (v [m/s], omega [rad/s]) held in each cycle, as the robot executed it
    stalled: NDArray[np.bool_]  # (n,): the cycle's move was undone

    @property
    def velocities(self) -> FloatArray:
        """(n + 1, 2): the velocity each pose was reached with (zero at the start and after a stall)."""
        out = np.zeros((self.poses.shape[0], 2))
        out[1:] = np.where(self.stalled[:, None], 0.0, self.commands)
        return out


def trace_rollout(world: World, table: FloatArray, rollout: Rollout, cycles_per_state: int) -> CycleTrace:
    """``rollout`` again, cycle by cycle, in ``world`` with the action table (3, 2) it ran under."""
    commands = world.robot.clip(table[rollout.actions]).reshape(-1, 2)
    poses, stalled = world.trace(rollout.poses[0], commands, cycles_per_state)
    poses = np.concatenate([rollout.poses[:1], poses])
    if not np.array_equal(poses[::cycles_per_state], rollout.poses):
        raise WallfollowError("a rollout does not replay in this world and config (was it made in another?)")
    return CycleTrace(poses, np.repeat(commands, cycles_per_state, axis=0), stalled)


@dataclass(frozen=True)
class BagSummary:
    """What a bag holds: its folder, the messages per topic and the simulated time it spans."""

    path: Path
    messages: dict[str, int]
    duration_s: float

    def describe(self) -> str:
        """e.g. ``2402 scans over 120.05 s, 9613 messages on 7 topics``."""
        total = sum(self.messages.values())
        scans = self.messages.get(msgs.SCAN, 0)
        return f"{scans} scans over {self.duration_s:.2f} s, {total} messages on {len(self.messages)} topics"


class _BagOut:
    """A rosbag2 writer with the rollout topics registered, writing ``ros_msgs`` messages."""

    def __init__(self, writer: Writer) -> None:
        self.writer = writer
        self.connections: dict[str, Connection] = {}
        for topic, msgtype in msgs.TOPIC_TYPES.items():
            latched = topic in (msgs.MAP, msgs.TF_STATIC)
            self.connections[topic] = writer.add_connection(
                topic,
                msgtype,
                typestore=msgs.TYPESTORE,
                offered_qos_profiles=[msgs.LATCHED_QOS] if latched else (),
            )

    def write(self, topic: str, t_ns: int, message: Any) -> None:
        self.writer.write(self.connections[topic], t_ns, msgs.serialize(message))


def check_new_bag(path: Path) -> Path:
    """``path``, refused if it exists: a bag is written into a new folder."""
    path = Path(path)
    if path.exists():
        raise WallfollowError("exists; choose a new folder for the bag", str(path))
    return path


@contextmanager
def staged_bag(path: Path) -> Iterator[Writer]:
    """A writer of a new rosbag2 folder ``path`` (``path/NAME.mcap``, zstd chunks, + ``metadata.yaml``)
    that appears complete when the block ends, or not at all."""
    path = check_new_bag(path)
    staging = path.parent / f".{path.name}.tmp{os.getpid()}"  # the bag's file is named after its folder
    shutil.rmtree(staging, ignore_errors=True)
    try:
        staging.mkdir(parents=True)
        writer = Writer(staging / path.name, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        with writer:
            yield writer
        os.replace(staging / path.name, path)
    except (WriterError, OSError) as exc:
        raise WallfollowError(f"cannot write the bag: {exc}", str(path)) from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def write_rollout_bag(path: Path, cfg: Config, world: str, rollouts: Sequence[Rollout]) -> BagSummary:
    """A new bag folder ``path`` of ``rollouts`` made with ``cfg`` in ``world`` (see the module doc)."""
    loaded = load_map(world, cfg.stage4_obstacle_return)
    sim = make_world(cfg, loaded, 1)
    table = sim.robot.clip(action_commands(cfg))
    traces = [trace_rollout(sim, table, r, cfg.episode.cycles_per_state) for r in rollouts]
    with staged_bag(path) as writer:
        bag = _BagOut(writer)
        bag.write(msgs.TF_STATIC, 0, msgs.static_transforms(sim.laser))
        bag.write(msgs.MAP, 0, msgs.occupancy_grid(loaded.grid))
        end_ns = _write_rollouts(bag, cfg, sim, rollouts, traces)
    counts = {c.topic: writer.counts[c.id] for c in bag.connections.values()}
    return BagSummary(Path(path), counts, end_ns / msgs.NS_PER_S)


def _write_rollouts(
    bag: _BagOut, cfg: Config, sim: World, rollouts: Sequence[Rollout], traces: Sequence[CycleTrace]
) -> int:
    """Every rollout's cycles, one after another; returns the last scan's time [ns]."""
    cycle_ns = msgs.ns_of_s(cfg.episode.cycle_s)
    cycles = cfg.episode.cycles_per_state
    encoder = StateEncoder(cfg.encoder)
    t0 = 0
    t_ns = 0
    for episode, (r, tr) in enumerate(zip(rollouts, traces, strict=True)):
        scans = sim.scan_at(tr.poses)
        velocities = tr.velocities
        for j in range(tr.poses.shape[0]):
            t_ns = t0 + j * cycle_ns
            bag.write(msgs.TF, t_ns, msgs.robot_transform(t_ns, tr.poses[j]))
            bag.write(msgs.ODOM, t_ns, msgs.odometry(t_ns, tr.poses[j], *velocities[j]))
            bag.write(msgs.SCAN, t_ns, msgs.laser_scan(t_ns, scans[j], sim.laser, cfg.episode.cycle_s))
            if j % cycles == 0:
                k = j // cycles
                last = k == r.actions.size
                bag.write(msgs.STATE, t_ns, msgs.state_message(
                    encoder.decode(int(r.states[k])), int(r.states[k]),
                    None if last else int(r.actions[k]), float(r.rewards[k - 1]) if k > 0 else None,
                    episode, k, k * cfg.state_s, r.end if last else "",
                ))  # fmt: skip
            if j < tr.commands.shape[0]:
                bag.write(msgs.CMD_VEL, t_ns, msgs.twist(*tr.commands[j]))
        t0 = t_ns + cycle_ns
    return t_ns
